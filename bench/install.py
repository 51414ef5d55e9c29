"""A whole non-editable install from scratch: a fresh venv in a tmp folder, ``pip install`` of a copy of the
source with every dependency from the package index, then ``dualarm build-db --robot baxter``, ``inspect``
and ``plan-place`` run from a folder that is not the source tree. Prints the time of each step.

The fast variant (the dependencies borrowed from this venv, ``--no-deps``) is in the test suite:
``tests/test_install.py``. This one also checks that pyproject.toml's dependency list is complete.

Run: ``nice .venv/bin/python bench/install.py`` (minutes: it installs pinocchio, numba, scipy, dask, ...).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_install import copy_sources  # noqa: E402

SMALL = "[grasp]\nmax_grasps = 60\n\n[regrasp]\nhandover_grid = [1, 1, 1]\norientation_spins = 1\n"


def step(label: str, args: list, cwd: Path) -> subprocess.CompletedProcess:
    started = time.perf_counter()
    r = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True)
    print(f"  {label:<44} {time.perf_counter() - started:7.1f} s  exit {r.returncode}", flush=True)
    if r.returncode != 0:
        print(r.stderr[-2000:])
        sys.exit(1)
    return r


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        src = copy_sources(tmp / "src")
        env = tmp / "venv"
        print("non-editable install into a fresh venv, dependencies from the package index")
        started = time.perf_counter()
        venv.create(env, with_pip=True)
        print(f"  {'python -m venv':<44} {time.perf_counter() - started:7.1f} s")
        step("pip install SRC (with dependencies)", [env / "bin" / "python", "-m", "pip", "install", "--quiet", src], tmp)
        shutil.rmtree(src)
        work = tmp / "work"
        work.mkdir()
        shutil.copy(ROOT / "objects" / "bar.stl", work / "bar.stl")
        shutil.copy(ROOT / "objects" / "fixtures" / "tray.stl", work / "tray.stl")
        (work / "small.toml").write_text(SMALL)
        dualarm = env / "bin" / "dualarm"
        step("build-db --object bar.stl --robot baxter", [dualarm, "build-db", "--object", "bar.stl", "--robot",
                                                           "baxter", "--out", "bar.h5", "--params", "small.toml"], work)
        step("build-db --environment tray.stl", [dualarm, "build-db", "--environment", "tray.stl", "--out",
                                                 "tray.h5"], work)
        r = step("inspect bar.h5", [dualarm, "inspect", "bar.h5"], work)
        assert "baxter" in r.stdout
        step("plan-place bar in the tray", [dualarm, "plan-place", "--object-db", "bar.h5", "--env-db", "tray.h5",
                                            "--point", "0,0,0.01", "--top", "1"], work)
        print("  the robot description came from", subprocess.run(
            [env / "bin" / "python", "-c", "import dualarm_cli.io.robotfile as r; print(r.ROBOTS_DIR)"],
            capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()

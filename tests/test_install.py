"""A real (non-editable) install: `pip install` of a copy of the source into a fresh venv in a tmp folder, then
`dualarm build-db --robot baxter` and `dualarm inspect` run from a folder that is not the source tree, so the robot
descriptions must come from the installed package (package data), not from the checkout's `robots/`.

To stay fast (about 10 s) the fresh venv borrows the dependencies of the running interpreter's site-packages
(`--no-deps`, a .pth file; the editable install's finder is not copied). `bench/install.py` does the whole
`pip install .` with its dependencies from the package index (slow: minutes)."""

import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "setup.py", "README.md", "dualarm_cli", "robots")


def copy_sources(dest: Path) -> Path:
    dest.mkdir()
    for name in SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy(src, dest / name)
    return dest


def test_a_non_editable_install_finds_its_robots(tmp_path, small_params):
    src = copy_sources(tmp_path / "src")
    env = tmp_path / "venv"
    venv.create(env, with_pip=False)                    # this interpreter's pip installs into it (--python)
    python = env / "bin" / "python"
    site = Path(subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    deps = Path(sysconfig.get_paths()["purelib"])
    lines = [str(deps)] + [p.read_text() for p in deps.glob("*.pth") if not p.name.startswith("__editable__")]
    (site / "borrowed_deps.pth").write_text("\n".join(lines) + "\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps",
                        str(src)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    shutil.rmtree(src)                                  # the install must not need its source
    work = tmp_path / "work"
    work.mkdir()
    shutil.copy(ROOT / "objects" / "bar.stl", work / "bar.stl")
    dualarm = env / "bin" / "dualarm"
    where = subprocess.run([python, "-c", "import dualarm_cli.io.robotfile as r; print(r.ROBOTS_DIR)"],
                           capture_output=True, text=True, cwd=work)
    assert Path(where.stdout.strip()) == site / "dualarm_cli" / "robots", where.stderr
    build = subprocess.run([dualarm, "build-db", "--object", "bar.stl", "--robot", "baxter", "--out", "bar.h5",
                            "--params", small_params], capture_output=True, text=True, cwd=work, timeout=300)
    assert build.returncode == 0, build.stderr
    shown = subprocess.run([dualarm, "inspect", "bar.h5"], capture_output=True, text=True, cwd=work)
    assert shown.returncode == 0 and "baxter" in shown.stdout, shown.stderr
    unknown = subprocess.run([dualarm, "build-db", "--object", "bar.stl", "--robot", "nope", "--out", "x.h5"],
                             capture_output=True, text=True, cwd=work)
    assert unknown.returncode == 2 and "baxter" in unknown.stderr and "dual_panda" in unknown.stderr

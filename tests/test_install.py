"""A real (non-editable) install: `pip install` of a copy of the source into a fresh venv in a tmp folder, then
`dualarm` run from a folder that is not the source tree, so the robot descriptions must come from the installed
package (package data), not from the checkout's `robots/`: `--robot baxter` resolves there, `inspect` reads a
database, an unknown robot lists the shipped ones.

To stay fast the fresh venv borrows the dependencies of the running interpreter's site-packages (`--no-deps`, a
.pth file; the editable install's finder is not copied), and no object is built (a first IK run compiles the numba
kernel anew for the installed copy: tens of seconds). `bench/install.py` does the whole `pip install .` with its
dependencies from the package index and builds an object database for baxter (slow: minutes)."""

import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path
from conftest import OBJECTS, ROOT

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


def test_a_non_editable_install_finds_its_robots(tmp_path, small_params, dualarm):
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
    shutil.copy(OBJECTS / "bar.stl", work / "bar.stl")
    built = dualarm("build-db", "--object", work / "bar.stl", "--out", work / "bar.h5", "--params", small_params)
    assert built.returncode == 0, built.stderr           # by the source tree: the installed copy reads it
    installed = env / "bin" / "dualarm"
    where = subprocess.run([python, "-c", "import dualarm_cli.io.robotfile as r; print(r.ROBOTS_DIR)"],
                           capture_output=True, text=True, cwd=work)
    assert Path(where.stdout.strip()) == site / "dualarm_cli" / "robots", where.stderr
    spec = subprocess.run([python, "-c", "from dualarm_cli.io.robotfile import load_robot_spec as l\n"
                           "for r in ('baxter', 'dual_panda'): s = l(r); print(s.path, s.urdf.is_file())"],
                          capture_output=True, text=True, cwd=work)
    assert spec.returncode == 0, spec.stderr
    for line, robot in zip(spec.stdout.splitlines(), ("baxter", "dual_panda")):
        assert line == f"{site / 'dualarm_cli' / 'robots' / robot}.toml True"
    shown = subprocess.run([installed, "inspect", "bar.h5"], capture_output=True, text=True, cwd=work)
    assert shown.returncode == 0 and "baxter" in shown.stdout, shown.stderr
    env_db = subprocess.run([installed, "build-db", "--environment", "bar.stl", "--out", "bar_env.h5"],
                            capture_output=True, text=True, cwd=work)
    assert env_db.returncode == 0, env_db.stderr
    unknown = subprocess.run([installed, "build-db", "--object", "bar.stl", "--robot", "nope", "--out", "x.h5"],
                             capture_output=True, text=True, cwd=work)
    assert unknown.returncode == 2 and "baxter" in unknown.stderr and "dual_panda" in unknown.stderr

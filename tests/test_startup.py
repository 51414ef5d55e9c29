"""Start-up: the IK kernel compiled ahead of time gives the JIT kernel's bytes, and each command imports only
the libraries its work needs (a command run in a fresh interpreter, its loaded modules listed)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import DEMO_SCENE, OBJECTS, ROOT
from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.params import IKParams
from dualarm_cli.robot import aot, ik
from dualarm_cli.robot.kinematics import fk
from dualarm_cli.robot.model import load_robot


def test_the_compiled_kernel_gives_the_jit_kernels_bytes(monkeypatch):
    if not aot.is_current():
        pytest.skip("the IK kernel is not compiled ahead of time here (python -m dualarm_cli.robot.aot)")
    from dualarm_cli.robot import _ik_aot, _ik_kernel

    assert ik.solve_batch is _ik_aot.solve_batch            # current: the compiled one is the one in use
    arm = load_robot(load_robot_spec("baxter")).arms["left"]
    rng = np.random.default_rng(5)
    q = rng.uniform(arm.lower, arm.upper, (400, 7))
    T = fk(arm.chain, q)
    T[::3, :3, 3] += rng.normal(0.0, 0.2, (len(T[::3]), 3))   # some unreachable or hard: restarts, stalls, limits
    params = IKParams(restarts=6)
    compiled = ik.solve_ik(arm.chain, T, params, seed=11)
    monkeypatch.setattr(ik, "solve_batch", _ik_kernel.solve_batch)
    jit = ik.solve_ik(arm.chain, T, params, seed=11)
    assert 0.3 < compiled.ok.mean() < 1.0 and compiled.seeds.max() > 1
    for name in ("ok", "q", "position_error", "rotation_error", "out_of_reach", "seeds"):
        assert getattr(compiled, name).tobytes() == getattr(jit, name).tobytes(), name


def test_a_stale_compiled_kernel_is_not_used(monkeypatch):
    monkeypatch.setattr(aot, "source_hash", lambda: -1)      # as if _ik_kernel.py had changed since compiling
    from dualarm_cli.robot import _ik_kernel

    assert ik.load_kernel() is _ik_kernel.solve_batch


PROBE = """
import json, sys
from dualarm_cli.cli import cli
try:
    cli.main(sys.argv[1:], prog_name="dualarm", standalone_mode=False)
finally:
    sys.stdout.flush()
    heavy = ("numba", "trimesh", "scipy", "pinocchio", "coal", "toppra", "ompl", "matplotlib", "dask", "h5py",
             "mujoco", "coacd")
    print(json.dumps(sorted(m for m in heavy if m in sys.modules)), file=sys.stderr)
"""


def loaded(*args) -> list[str]:
    r = subprocess.run([sys.executable, "-c", PROBE, *map(str, args)], capture_output=True, text=True, cwd=ROOT,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stderr.strip().splitlines()[-1])


def test_commands_import_only_what_they_use(tmp_path, dualarm, small_params):
    db = tmp_path / "bar.h5"
    assert dualarm("build-db", "--object", OBJECTS / "bar.stl", "--out", db,
                   "--params", small_params).returncode == 0
    assert loaded("inspect", db) == ["h5py"]
    pickplace = loaded("plan-pickplace", "--object-db", db, "--scene", DEMO_SCENE,
                       "--start", "0.7,-0.6,-0.17,0,0,0,1", "--goal", "0.7,-0.45,-0.17,0,0,0,1", "--postures-only",
                       "--workers", "1")
    assert not {"toppra", "ompl", "matplotlib", "dask", "mujoco", "coacd"} & set(pickplace), pickplace   # no motion
    # layer, no Dask, no physics (only `dualarm simulate` imports MuJoCo)
    assert ("numba" in pickplace) == (not aot.is_current()), pickplace

"""Hostile TOML through the CLI (issue 24, item 7: TOML and `--params` ranges): nesting 100,000 deep, nan and inf,
integers no float holds, and every build parameter outside its range exit 2 within seconds with one `Error:` line
naming the file, the key and its range (a regrasp set too large: the poses and the memory it would take); nothing
is written."""

import subprocess
import sys
import time
from dataclasses import fields

import pytest

from conftest import OBJECTS, ROOT, assert_input_error


def build(tmp_path, params_text, timeout=60):
    """``build-db --object bar.stl --params P``: the result, the seconds it took, and whether it wrote."""
    params, out = tmp_path / "p.toml", tmp_path / "bar.h5"
    params.write_text(params_text)
    started = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "dualarm_cli", "build-db", "--object", str(OBJECTS / "bar.stl"),
                        "--params", str(params), "--out", str(out)], capture_output=True, text=True, cwd=ROOT,
                       timeout=timeout)
    return r, time.monotonic() - started, out.exists()


@pytest.mark.parametrize("text, words", [
    ("[grasp]\nmax_grasps = " + "[" * 100_000 + "]" * 100_000 + "\n", ["nested too deeply"]),
    ("[contact]\nfriction = nan\n", ["contact.friction = nan", "finite"]),
    ("[contact]\nfriction = inf\n", ["contact.friction = inf", "finite"]),
    ("[regrasp]\nhandover_half_extent = [nan, 0.08, 0.08]\n", ["handover_half_extent[0] = nan"]),
    ("[grasp]\nmax_grasps = 1" + "0" * 400 + "\n", ["grasp.max_grasps", "401 digits"]),
    ("[grasp]\nmax_grasps = " + "7" * 5000 + "\n", ["thousands of digits"]),
    ("[grasp]\nmax_grasps = -5\n", ["[grasp] max_grasps = -5", ">= 1 and <= 20000"]),
    ("[grasp]\nmax_grasps = 0\n", ["[grasp] max_grasps = 0", ">= 1"]),
    ("[grasp]\nmax_grasps = 1000000000000000000000000000000\n", ["max_grasps", "31 digits"]),
    ("[grasp]\nmax_grasps = 1000000000000\n", ["max_grasps = 1000000000000", "<= 20000"]),
    ("[grasp]\nmax_candidates = -1\n", ["[grasp] max_candidates = -1", ">= 1"]),
    ("[regrasp]\norientation_spins = 0\n", ["[regrasp] orientation_spins = 0", ">= 1"]),
    ("[regrasp]\nhandover_grid = [-1, 2, 2]\n", ["[regrasp] handover_grid = [-1, 2, 2]", ">= 1", "each element"]),
    ("[mesh]\ndefault_density = 0\n", ["[mesh] default_density = 0", "> 0"]),
    ("[mesh]\ndefault_density = -2700\n", ["[mesh] default_density = -2700", "> 0"]),
    ("[contact]\nfriction = -0.1\n", ["[contact] friction = -0.1", ">= 0 and <= 10"]),
    ("[regrasp]\nhandover_grid = [1000, 1000, 1000]\n", ["48,000,000,000 handover poses", "GiB", "at most 20,000"]),
    ("[regrasp]\nhandover_grid = [40, 40, 40]\n", ["3,072,000 handover poses", "at most 20,000"]),
    ("[regrasp]\norientation_subdivisions = 11\n", ["orientation_subdivisions", "<= 8"]),
    ("[regrasp]\norientation_subdivisions = 4\n", ["81,984 handover poses", "GiB"]),
    ("[regrasp]\nhandover_grid = [5, 5, 5]\n[grasp]\nmax_grasps = 5000\n", ["30,000,000 IK targets"]),
])
def test_params_out_of_range(tmp_path, text, words):
    r, seconds, wrote = build(tmp_path, text)
    assert_input_error(r, "--params", "p.toml", *words)
    assert seconds < 30 and not wrote


def test_every_build_parameter_has_a_range_and_its_default_lies_in_it():
    from dualarm_cli.builder import BuildParams
    from dualarm_cli.params import RANGES, check_ranges

    defaults = BuildParams()
    for group in (defaults.cluster, defaults.contact, defaults.mesh, defaults.grasp, defaults.regrasp):
        assert set(RANGES[type(group)]) == {f.name for f in fields(group)}, type(group).__name__
        check_ranges(group, type(group).__name__)


def test_the_edges_of_a_range_are_accepted(tmp_path):
    """One build at the low edges (1 grasp, 1 spin, a grid of one position): it builds, with what it was asked."""
    r, _, wrote = build(tmp_path, "[grasp]\nmax_grasps = 1\n[regrasp]\norientation_spins = 1\n"
                                  "handover_grid = [1, 1, 1]\n[contact]\nfriction = 10.0\n", timeout=300)
    assert r.returncode == 0, r.stderr
    assert wrote


@pytest.mark.parametrize("scene_text, words", [
    ('robot = "baxter"\nx = ' + "[" * 100_000 + "]" * 100_000 + "\n", ["scene file", "nested too deeply"]),
    ('robot = "baxter"\n[clearance]\narm_arm = nan\n', ["scene file", "clearance.arm_arm = nan"]),
    ('robot = "baxter"\n[[fixture]]\nname = "t"\nmesh = "../objects/fixtures/table.stl"\nscale = inf\n'
     'pose = "0,0,0,0,0,0,1"\n', ["scene file", "fixture[0].scale = inf"]),
])
def test_scene_toml_that_no_scene_can_be(tmp_path, scene_text, words):
    scene = tmp_path / "scene.toml"
    scene.write_text(scene_text)
    started = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "dualarm_cli", "plan-motion", "--scene", str(scene), "--start-q", "{}",
                        "--goal-q", "{}"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert_input_error(r, *words)
    assert time.monotonic() - started < 30

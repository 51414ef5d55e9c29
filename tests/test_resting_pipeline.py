"""Resting contact end to end, as a user runs it: plan-place | plan-pickplace --goal - | dualarm check -.

Start poses are trimesh's stable poses put exactly on the demo table's top (as a CAD model or a
camera gives them), then 1.5 mm into it (accepted: within the 2 mm sink allowance) and 3 mm
into it (exit 1, the reason names the table and the depth).
"""

import json

import numpy as np
import pytest
import trimesh

from dualarm_cli.poses import pose_to_json
from conftest import DEMO_SCENE, OBJECTS, TABLE_TOP, tray_db

PART = "l_bracket"


@pytest.fixture(scope="module")
def dbs(tmp_path_factory, small_params):
    from conftest import run_cli

    out = tmp_path_factory.mktemp("resting")
    obj = out / f"{PART}.h5"
    assert run_cli("build-db", "--object", OBJECTS / f"{PART}.stl", "--out", obj, "--params", small_params,
                   "--workers", "1").returncode == 0
    return obj, tray_db(tmp_path_factory)        # built once a run (conftest.py)


def resting_starts(count=2):
    """The most probable stable poses of the part, its centre of mass over (0.7, -0.7), touching the table."""
    mesh = trimesh.load(OBJECTS / f"{PART}.stl", force="mesh")
    transforms, probability = trimesh.poses.compute_stable_poses(mesh)
    starts = []
    for T in transforms[np.argsort(-probability)][:count]:
        T = T.copy()
        com = T[:3, :3] @ mesh.center_mass + T[:3, 3]
        T[:3, 3] += [0.7 - com[0], -0.7 - com[1], TABLE_TOP - (mesh.vertices @ T[:3, :3].T + T[:3, 3])[:, 2].min()]
        starts.append(T)
    return starts


def place_then_pick(dualarm, dbs, T_start, *place_flags):
    obj, env = dbs
    place = dualarm("plan-place", "--object-db", obj, "--env-db", env, "--env-pose", "0.65,0.65,-0.18,0,0,0,1",
                    "--point", "0,0,0.01", "--top", "1", *place_flags)
    assert place.returncode == 0, place.stderr
    plan = dualarm("plan-pickplace", "--postures-only", "--object-db", obj, "--scene", DEMO_SCENE, "--start", json.dumps(pose_to_json(T_start)),
                   "--goal", "-", "--workers", "1", input=place.stdout)
    return place, plan


def test_exactly_resting_starts_are_picked_and_the_plan_checks(dbs, dualarm):
    for T in resting_starts():
        place, plan = place_then_pick(dualarm, dbs, T)
        assert plan.returncode == 0, plan.stdout + plan.stderr
        out = json.loads(plan.stdout)
        assert out["contact_params"] == json.loads(place.stdout)["contact_params"]
        check = dualarm("check", "-", "--scene", DEMO_SCENE, input=plan.stdout)
        assert check.returncode == 0, check.stdout


def test_a_start_sunk_1_5_mm_is_accepted_and_3_mm_is_refused_with_the_depth(dbs, dualarm):
    T = resting_starts(1)[0]
    sunk = T.copy()
    sunk[2, 3] -= 0.0015
    _, plan = place_then_pick(dualarm, dbs, sunk)
    assert plan.returncode == 0, plan.stdout + plan.stderr
    deep = T.copy()
    deep[2, 3] -= 0.003
    _, plan = place_then_pick(dualarm, dbs, deep)
    assert plan.returncode == 1
    reason = json.loads(plan.stdout)["reason"]
    assert "start" in reason and "sinks 3.00 mm into fixture table" in reason


def test_the_friction_a_placement_was_judged_with_travels_with_it(dbs, dualarm):
    place, plan = place_then_pick(dualarm, dbs, resting_starts(1)[0], "--friction", "0.3", "--sink-allowance", "0.001")
    line = json.loads(place.stdout)
    assert line["contact_params"] == {"friction": 0.3, "sink_allowance": 0.001, "band": 0.0002}
    assert plan.returncode == 0, plan.stderr
    assert json.loads(plan.stdout)["contact_params"] == line["contact_params"]
    bad = dualarm("plan-pickplace", "--postures-only", "--object-db", dbs[0], "--scene", DEMO_SCENE, "--start", "0.7,-0.7,-0.15,0,0,0,1",
                  "--goal", "-", input=json.dumps({**line, "contact_params": {"friction": -1}}) + "\n")
    assert bad.returncode == 2 and "friction" in bad.stderr and "Traceback" not in bad.stderr


def test_absurd_coordinates_exit_2_naming_the_pose(dbs, dualarm):
    for start in ("1e308,0,0,0,0,0,1", "0.7,-0.7,150,0,0,0,1"):
        r = dualarm("plan-pickplace", "--postures-only", "--object-db", dbs[0], "--scene", DEMO_SCENE, "--start", start,
                    "--goal", "0.7,-0.7,-0.15,0,0,0,1")
        assert r.returncode == 2, r.stderr
        assert r.stderr.startswith("Error: --start") and "100 m" in r.stderr and len(r.stderr.splitlines()) == 1
    r = dualarm("plan-place", "--object-db", dbs[0], "--env-db", dbs[1], "--point", "0,0,1e308")
    assert r.returncode == 2 and "--point" in r.stderr

"""`plan-pickplace` on real parts, fixtures and databases: every plan passes `dualarm check`; the
handover goes both ways; bad queries exit 1 with a reason, bad inputs exit 2."""

import json
from pathlib import Path

import numpy as np
import pytest

from dualarm_cli.builder import BuildParams, build_environment_database, build_object_database
from dualarm_cli.db.hdf5 import read_database, write_database
from dualarm_cli.errors import NoSolution
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.params import GraspParams, MeshParams, RegraspParams
from dualarm_cli.placement.planner import plan_place
from dualarm_cli.check import check_plan
from dualarm_cli.planning.pickplace import plan_pickplace as _plan_pickplace
from conftest import DEMO_SCENE, OBJECTS, TABLE_TOP, no_plan_text, on_table, same_pose
from dualarm_cli.contract.plan import plan_from_json
from dualarm_cli.poses import pose_to_json


def plan_pickplace(*args, **kwargs):
    """The postures of a plan (the graph is the subject here; tests/test_motion.py tests the motions)."""
    return _plan_pickplace(*args, postures_only=True, **kwargs)


# Smaller databases than the defaults, to keep the suite fast: 200 grasps a hand, 96 handover poses.
SMALL = BuildParams(grasp=GraspParams(max_grasps=200), regrasp=RegraspParams(handover_grid=(1, 1, 2)), workers=2)


def fixture_pose(name):
    return {"tray": [0.65, 0.65], "cup_holder": [0.60, -0.25], "slot_holder": [0.60, 0.30]}[name]


@pytest.fixture(scope="module")
def dbs(tmp_path_factory):
    out = tmp_path_factory.mktemp("pickplace")
    spec = load_robot_spec("baxter")
    paths = {}
    for part in ("l_bracket", "peg", "bar"):
        paths[part] = write_database(out / f"{part}.h5", build_object_database(load_mesh(OBJECTS / f"{part}.stl"),
                                                                              spec, None, SMALL))
    for fixture in ("tray", "cup_holder", "slot_holder"):
        mesh = load_mesh(OBJECTS / "fixtures" / f"{fixture}.stl",
                         max_extent=MeshParams().max_environment_extent)
        paths[fixture] = write_database(out / f"{fixture}_env.h5", build_environment_database(mesh))
    return paths


def placed_in(dbs, part, fixture, point_z):
    """The nearest stable placement of ``part`` in ``fixture`` (as the demo scene places it) by plan_place."""
    T_world_env = np.eye(4)
    T_world_env[:3, 3] = [*fixture_pose(fixture), TABLE_TOP]
    result = plan_place(read_database(dbs[part], "object"), read_database(dbs[fixture], "environment"),
                        T_world_env, np.array([0.0, 0.0, point_z]), top=1)
    return result.placements[0]


def assert_valid(plan):
    report = check_plan(json.loads(json.dumps(plan.to_json())))
    assert report.ok, report.failures


def holders(plan):
    return [tuple(sorted(s.holding)) for s in plan.steps]


def test_pipeline_right_to_left_into_the_tray(dbs, dualarm):
    """The part lies where only the right arm reaches; the tray is where only the left arm reaches."""
    place = dualarm("plan-place", "--object-db", dbs["l_bracket"], "--env-db", dbs["tray"],
                    "--env-pose", "0.65,0.65,-0.18,0,0,0,1", "--point", "0,0,0.01", "--top", "2")
    assert place.returncode == 0, place.stderr
    start = json.dumps(pose_to_json(on_table(0.7, -0.7, 0.03)))
    r = dualarm("plan-pickplace", "--postures-only", "--object-db", dbs["l_bracket"], "--scene", DEMO_SCENE, "--start", start,
                "--goal", "-", "--workers", "2", input=place.stdout)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    plan = plan_from_json(out)
    # one grasp change from the right hand to the left: a handover, or a put-down when its estimated duration
    # is shorter (the two differ by a few hundredths of a second here)
    assert out["strategy"] in ("handover", "place-regrasp")
    assert holders(plan)[0] == ("right",) and holders(plan)[-1] == ("left",)
    assert same_pose(out["goal"], json.loads(place.stdout.splitlines()[0])["pose"])
    assert all(Path(p).is_absolute() for p in (out["robot"]["urdf"], out["robot"]["srdf"], out["object"]["mesh"]))
    assert {"setup", "start_ik", "goal_ik", "planning", "total"} <= set(out["timing_s"])
    assert check_plan(out).ok


def test_left_to_right_out_of_the_tray(dbs):
    start = placed_in(dbs, "l_bracket", "tray", 0.01).T_world_object
    plan = plan_pickplace(dbs["l_bracket"], DEMO_SCENE, start, on_table(0.7, -0.7, 0.03), workers=1)
    # one change from the left hand to the right: a handover or a put-down, whichever is estimated quicker
    assert plan.strategy in ("handover", "place-regrasp")
    assert holders(plan)[0] == ("left",) and holders(plan)[-1] == ("right",)
    assert_valid(plan)


def test_peg_into_the_cup_holder_and_forced_strategies(dbs):
    goal = placed_in(dbs, "peg", "cup_holder", 0.01).T_world_object
    start = on_table(0.50, 0.15, 0.04)
    auto = plan_pickplace(dbs["peg"], DEMO_SCENE, start, goal, workers=1)
    assert_valid(auto)
    found = []
    for strategy in ("right", "left", "handover"):
        try:
            plan = plan_pickplace(dbs["peg"], DEMO_SCENE, start, goal, strategy=strategy, workers=1)
        except NoSolution:
            continue
        found.append(strategy)
        assert_valid(plan)
        assert _cost(auto) <= _cost(plan) + 1e-9        # auto is the cheapest of them
        if strategy != "handover":
            assert holders(plan) == [(strategy,), (strategy,)]
    assert auto.strategy in found and len(found) >= 2


def _cost(plan):
    """The manipulation graph's weight of the plan (s)."""
    return plan.cost_s


def test_bar_on_its_edge_goes_upright_into_the_slot_holder(dbs):
    goal = placed_in(dbs, "bar", "slot_holder", 0.01).T_world_object
    assert abs(goal[2, 0]) > 1 - 1e-6              # upright: the bar's long x axis is vertical
    start = on_table(0.50, -0.30, 0.02)
    start[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]   # on its 10 x 2 cm edge: the 4 cm y axis vertical
    plan = plan_pickplace(dbs["bar"], DEMO_SCENE, start, goal, workers=1)
    assert_valid(plan)


def test_one_arm_cannot_reach_across(dbs):
    start = on_table(0.7, -0.7, 0.03)
    goal = placed_in(dbs, "l_bracket", "tray", 0.01).T_world_object
    with pytest.raises(NoSolution, match="right"):
        plan_pickplace(dbs["l_bracket"], DEMO_SCENE, start, goal, strategy="right", workers=1)


def test_no_plan_and_bad_input_exit_codes(dbs, dualarm, tmp_path):
    base = ["plan-pickplace", "--postures-only", "--object-db", dbs["l_bracket"], "--scene", DEMO_SCENE]
    reachable = "0.55,-0.3,-0.1499,0,0,0,1"
    far = dualarm(*base, "--start", "1.15,0.0,-0.1499,0,0,0,1", "--goal", reachable)
    assert far.returncode == 1 and json.loads(far.stdout)["status"] == "no_plan"
    assert "0 collision-free" in no_plan_text(json.loads(far.stdout))
    wall = dualarm(*base, "--start", reachable, "--goal", "0.755,0.65,-0.1499,0,0,0,1")   # across the tray's +x wall
    assert wall.returncode == 1 and "tray" in no_plan_text(json.loads(wall.stdout))
    air = dualarm(*base, "--start", reachable, "--goal", "0.55,-0.3,-0.10,0,0,0,1")       # 5 cm above the table
    assert air.returncode == 1 and "does not touch the fixtures (it hovers" in json.loads(air.stdout)["reason"]
    heavy = dualarm(*base, "--start", reachable, "--goal", reachable, "--mass", "5")     # over 2 x 2.2 kg
    assert heavy.returncode == 1 and "payload" in json.loads(heavy.stdout)["reason"]
    light = dualarm(*base, "--start", reachable, "--goal", reachable, "--mass", "-1")
    assert light.returncode == 2 and "--mass" in light.stderr and "Traceback" not in light.stderr
    nan = dualarm(*base, "--start", "nan,0,0,0,0,0,1", "--goal", reachable)
    assert nan.returncode == 2 and "--start" in nan.stderr and "Traceback" not in nan.stderr
    panda = tmp_path / "panda.toml"
    panda.write_text(DEMO_SCENE.read_text().replace('robot = "baxter"', 'robot = "dual_panda"')
                     .replace("../objects/", str(OBJECTS) + "/"))
    other = dualarm("plan-pickplace", "--postures-only", "--object-db", dbs["l_bracket"], "--scene", panda, "--start", reachable,
                    "--goal", reachable)
    assert other.returncode == 2 and "built for robot" in other.stderr and "Traceback" not in other.stderr


def test_the_same_query_gives_the_same_plan_with_any_number_of_workers(dbs):
    start, goal = on_table(0.7, -0.7, 0.03), placed_in(dbs, "l_bracket", "tray", 0.01).T_world_object
    plans = [plan_pickplace(dbs["l_bracket"], DEMO_SCENE, start, goal, workers=w).to_json() for w in (1, 2)]
    for plan in plans:
        del plan["timing_s"]
    assert json.dumps(plans[0]) == json.dumps(plans[1])

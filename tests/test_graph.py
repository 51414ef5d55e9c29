"""The manipulation graph in the demo scene: auto picks one arm, a handover, a put-down-and-regrasp or both
hands as the geometry and the payload require; every plan passes `dualarm check`."""

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from dualarm_cli.builder import BuildParams, build_object_database
from dualarm_cli.db.hdf5 import write_database
from dualarm_cli.errors import NoSolution
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.params import GraspParams, RegraspParams
from dualarm_cli.check import check_plan
from dualarm_cli.planning.pickplace import plan_pickplace
from dualarm_cli.planning.plan import plan_from_json
from dualarm_cli.poses import pose_to_json

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "demo.toml"
TABLE_TOP = -0.18
GAP = 1e-4
# 500 grasps a hand as the defaults, 96 handover poses (the default has 384) to keep the build short
PARAMS = BuildParams(grasp=GraspParams(max_grasps=500), regrasp=RegraspParams(handover_grid=(1, 1, 2)), workers=2)
CUBE = 0.025     # a 2.5 cm cube: each hand takes it, but two hands at once find no handover posture


def on_table(x, y, half_height):
    T = np.eye(4)
    T[:3, 3] = [x, y, TABLE_TOP + half_height + GAP]
    return T


@pytest.fixture(scope="module")
def dbs(tmp_path_factory):
    out = tmp_path_factory.mktemp("graph")
    spec = load_robot_spec("baxter")
    cube = out / "cube.stl"
    trimesh.creation.box([CUBE] * 3).export(cube)
    return {name: write_database(out / f"{name}.h5", build_object_database(load_mesh(mesh), spec, None, PARAMS))
            for name, mesh in (("l_bracket", ROOT / "objects" / "l_bracket.stl"), ("cube", cube))}


def checked(plan):
    report = check_plan(json.loads(json.dumps(plan.to_json())))
    assert report.ok, report.failures
    return report


def holders(plan):
    return [tuple(sorted(s.holding)) for s in plan.steps]


def test_right_arm_only_when_it_reaches_both_poses(dbs):
    plan = plan_pickplace(dbs["l_bracket"], SCENE, on_table(0.7, -0.7, 0.03), on_table(0.8, -0.65, 0.03), workers=2)
    assert plan.strategy == "right" and [s.name for s in plan.steps] == ["pick", "place"]
    assert holders(plan) == [("right",), ("right",)]
    checked(plan)


def test_handover_from_the_right_only_start_to_the_left_only_goal(dbs):
    plan = plan_pickplace(dbs["l_bracket"], SCENE, on_table(0.7, -0.7, 0.03), on_table(0.45, 0.68, 0.03), workers=2)
    assert plan.strategy == "handover" and holders(plan) == [("right",), ("left", "right"), ("left",)]
    checked(plan)


def test_small_part_is_put_down_and_regrasped(dbs):
    start, goal = on_table(0.7, -0.7, CUBE / 2), on_table(0.5, 0.65, CUBE / 2)
    with pytest.raises(NoSolution, match="handover"):
        plan_pickplace(dbs["cube"], SCENE, start, goal, strategy="handover", workers=2)
    plan = plan_pickplace(dbs["cube"], SCENE, start, goal, workers=2)
    assert plan.strategy == "place-regrasp"
    assert [s.name for s in plan.steps] == ["pick", "regrasp_place", "regrasp_pick", "place"]
    assert holders(plan) == [("right",), ("right",), ("left",), ("left",)]
    rest = plan.steps[1].T_world_object
    assert np.allclose(rest, plan.steps[2].T_world_object)
    report = checked(plan)
    # the intermediate placement lies on the table: lifted 5 cm it is no longer a stable rest
    data = plan.to_json()
    for k in (1, 2):
        data["steps"][k]["object_pose"]["xyz"][2] += 0.05
    lifted = check_plan(data)
    assert {(f.step, f.claim) for f in lifted.failures if f.claim == "stable"} == {(1, "stable")}
    assert report.checked > lifted.checked - 5


def test_heavy_part_goes_with_both_hands(dbs, dualarm):
    start, goal = on_table(0.5, -0.2, 0.03), on_table(0.5, 0.2, 0.03)
    with pytest.raises(NoSolution, match="payload"):
        plan_pickplace(dbs["l_bracket"], SCENE, start, goal, strategy="right", workers=2, mass=3.0)
    r = dualarm("plan-pickplace", "--object-db", dbs["l_bracket"], "--scene", SCENE, "--mass", "3",
                "--start", json.dumps(pose_to_json(start)), "--goal", json.dumps(pose_to_json(goal)))
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    plan = plan_from_json(data)
    assert plan.strategy == "both" and plan.object.mass == 3.0
    assert holders(plan) == [("left", "right"), ("left", "right")]
    checked(plan)
    data["object"]["mass"] = 5.0       # more than Baxter's two arms (2 x 2.2 kg) lift
    assert {f.claim for f in check_plan(data).failures} == {"payload"}


def test_a_goal_no_arm_reaches_names_the_failing_stage(dbs, dualarm):
    r = dualarm("plan-pickplace", "--object-db", dbs["l_bracket"], "--scene", SCENE,
                "--start", "0.7,-0.7,-0.1499,0,0,0,1", "--goal", "1.15,0.0,-0.1499,0,0,0,1")
    assert r.returncode == 1
    out = json.loads(r.stdout)
    assert out["status"] == "no_plan" and "stage goal grasps" in out["reason"]
    assert "right hand at the goal: 0 of 500 grasps reach by IK" in out["reason"]

"""`dualarm check`: plans built by hand from IK solutions; a valid one passes, each kind of defect is
named by step and claim (exit 1), a malformed plan exits 2."""

import json
from dataclasses import replace

import numpy as np
import pytest

from dualarm_cli.check import check_plan
from dualarm_cli.contract.plan import ObjectRef, Plan, RobotRef, Step, plan_from_json
from dualarm_cli.motion.records import Grip
from dualarm_cli.robot.ik import solve_ik
from check_motion_plan import TABLE_TOP, WIDTH, box_cell, resting, top_grasp


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    return box_cell(tmp_path_factory.mktemp("check"))


def step(robot, name, T_world_object, T_object_tool, side="right", extra_arm=None):
    r = solve_ik(robot.arms[side].chain, (T_world_object @ T_object_tool)[None])
    assert r.ok[0]
    q_arm = {side: r.q}
    q_arm.update(extra_arm or {})
    q = robot.configuration(q_arm, {side: WIDTH}, n=1)[0]
    return Step(name, T_world_object, {side: Grip(T_object_tool, WIDTH)}, dict(zip(robot.joint_names(), q)))


def make_plan(setup, steps, start=None, goal=None):
    spec, robot, scene, box = setup
    return Plan("right", RobotRef.from_spec(spec), ObjectRef(box, 1.0, 0.1, np.zeros(3)), scene.fixtures,
                steps[0].T_world_object if start is None else start,
                steps[-1].T_world_object if goal is None else goal, tuple(steps), {"total": 0.0})


def valid_steps(setup):
    robot = setup[1]
    return [step(robot, "pick", resting(0.65, -0.45), top_grasp()),
            step(robot, "place", resting(0.55, -0.15), top_grasp())]


def failed(report):
    return {(f.step, f.claim) for f in report.failures}


def test_a_valid_plan_passes_and_survives_its_json(setup):
    plan = make_plan(setup, valid_steps(setup))
    report = check_plan(plan.to_json())
    assert report.ok, report.failures
    assert report.checked >= 20
    again = plan_from_json(json.loads(json.dumps(plan.to_json())))
    assert check_plan(again.to_json()).ok


def test_a_corrupted_q_breaks_forward_kinematics(setup):
    steps = valid_steps(setup)
    q = dict(steps[1].q)
    q["right_w1"] += 0.05          # about 6 mm at the tool, 0.05 rad
    steps[1] = replace(steps[1], q=q)
    assert (1, "fk.right") in failed(check_plan(make_plan(setup, steps).to_json()))


def test_a_joint_beyond_its_limit_and_a_missing_joint(setup):
    robot = setup[1]
    steps = valid_steps(setup)
    q = dict(steps[0].q)
    q["head_pan"] = float(robot.model.upperPositionLimit[0]) + 0.1
    steps[0] = replace(steps[0], q=q)
    q = dict(steps[1].q)
    del q["left_e1"]
    steps[1] = replace(steps[1], q=q)
    got = failed(check_plan(make_plan(setup, steps).to_json()))
    assert (0, "joint_limits") in got and (1, "complete_q") in got


def test_a_hand_in_the_table_collides(setup):
    robot = setup[1]
    T_world_tool = np.eye(4)
    T_world_tool[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T_world_tool[:3, 3] = [0.55, 0.35, TABLE_TOP - 0.02]            # 2 cm below the top, left of the slot holder
    r = solve_ik(robot.arms["left"].chain, T_world_tool[None])
    assert r.ok[0]
    steps = valid_steps(setup)
    steps[0] = step(robot, "pick", resting(0.65, -0.45), top_grasp(), extra_arm={"left": r.q})
    got = failed(check_plan(make_plan(setup, steps).to_json()))
    assert (0, "robot_fixture_collision") in got
    assert all(s == 0 for s, _ in got)


def test_an_object_inside_a_fixture_wall_collides(setup):
    robot = setup[1]
    steps = valid_steps(setup)
    steps[1] = step(robot, "place", resting(0.62, 0.0, lift=0.02), top_grasp())   # into the V-groove block
    got = failed(check_plan(make_plan(setup, steps).to_json()))
    assert (1, "object_fixture_collision") in got


def test_a_changed_grasp_breaks_continuity_only(setup):
    robot = setup[1]
    steps = valid_steps(setup)
    steps[1] = step(robot, "place", resting(0.55, -0.15), top_grasp(np.pi / 2))    # a valid grasp, but another one
    assert failed(check_plan(make_plan(setup, steps).to_json())) == {(1, "grasp_continuity")}


def test_a_goal_in_the_air_is_not_stable(setup):
    robot = setup[1]
    steps = valid_steps(setup)
    steps[1] = step(robot, "place", resting(0.55, -0.15, lift=0.05), top_grasp())
    assert failed(check_plan(make_plan(setup, steps).to_json())) == {(None, "stable")}


def test_start_and_goal_must_be_the_first_and_last_poses(setup):
    steps = valid_steps(setup)
    plan = make_plan(setup, steps, start=resting(0.65, -0.40), goal=resting(0.55, -0.15, lift=0.003))
    assert {"start", "goal"} <= {f.claim for f in check_plan(plan.to_json()).failures}


def test_cli_exit_codes(setup, tmp_path, dualarm):
    plan = make_plan(setup, valid_steps(setup)).to_json()
    good = tmp_path / "good.json"
    good.write_text(json.dumps(plan))
    r = dualarm("check", good)
    assert r.returncode == 0 and json.loads(r.stdout)["status"] == "valid"
    plan["steps"][1]["q"]["right_w1"] += 0.05
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(plan))
    r = dualarm("check", bad)
    report = json.loads(r.stdout)
    assert r.returncode == 1 and report["status"] == "invalid"
    assert {"step": 1, "claim": "fk.right"}.items() <= report["failures"][0].items()
    plan["steps"][1]["q"]["right_w1"] = float("nan")
    bad.write_text(json.dumps(plan))
    r = dualarm("check", bad)
    assert r.returncode == 2 and "right_w1" in r.stderr and "Traceback" not in r.stderr
    plan["steps"][1]["q"]["right_w1"] = 0.0      # a finite number again: NaN is refused before any field is read
    del plan["robot"]
    r = dualarm("check", "-", input=json.dumps(plan))
    assert r.returncode == 2 and "robot" in r.stderr

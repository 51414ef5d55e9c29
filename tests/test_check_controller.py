"""`dualarm check` judges what a controller executes: the Hermite interpolation a ROS joint_trajectory_controller
makes of the rows with their velocities (and accelerations). A plan whose rows are valid but whose velocities make
that curve overshoot fails the ``controller.*`` claim it breaks, and only the controller's claims
(tests/check_motion_plan.py builds the plan, tests/controller_plan.py gives it the smoothstep's own rates)."""

import copy
import json

import numpy as np
import pytest

from check_motion_plan import MotionPlan, description_with_accelerations
from conftest import run_cli
from controller_plan import smoothstep_rates, with_rates
from dualarm_cli.check import check_plan
from dualarm_cli.interpolation import derive_rates

CONTROLLER = {"controller.velocity", "controller.acceleration", "controller.joint_limits", "controller.fingers",
              "controller.self_collision", "controller.robot_fixture_collision", "controller.object_robot_collision",
              "controller.object_fixture_collision", "controller.two_hands"}


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    folder = tmp_path_factory.mktemp("controller")
    return MotionPlan(folder, description_with_accelerations(folder))


@pytest.fixture(scope="module")
def rated(made):
    return with_rates(made.json)


def failed(plan) -> dict:
    return {f.claim: f for f in check_plan(plan).failures}


def segment(plan, kind):
    return next(s for s in plan["motion"]["segments"] if s["kind"] == kind)


def test_a_plan_with_its_rates_passes_every_controller_claim(rated):
    report = check_plan(rated)
    assert report.ok, report.failures
    assert CONTROLLER <= set(report.judged)
    assert any(c.startswith("controller.clearance.") for c in report.judged)
    assert any("quintic" in n for n in report.notes)
    assert set(report.controller_clearance) == set(report.clearance)
    assert all(v is None or v["verdict"] == "proved" for v in report.controller_clearance.values())


def test_rows_only_velocities_are_the_splines_and_export_agrees(made):
    """The clamped spline through a smoothstep's rows is the smoothstep (a cubic with zero end velocities): check's
    derivation and export's (one function, dualarm_cli/interpolation.py) give its own velocities; the plan passes under
    the cubic interpolation."""
    for seg in made.json["motion"]["segments"]:
        t, q = np.array(seg["t"]), np.array(seg["q"])
        exact, exact_a = smoothstep_rates(t, q)
        assert np.allclose(derive_rates(t, q)[0], exact, atol=1e-9)
        v, a = derive_rates(t, q)
        assert np.allclose(v, exact, atol=1e-9) and np.allclose(a, exact_a, atol=1e-7)
    report = check_plan(made.json)
    assert report.ok, report.failures
    assert any("records no velocities" in n for n in report.notes) and any("cubic" in n for n in report.notes)


def test_velocities_too_fast_for_the_rows(rated):
    plan = copy.deepcopy(rated)
    seg = segment(plan, "transfer")
    seg["qd"] = (10 * np.array(seg["qd"])).tolist()          # the curve swings at 10 times the speed between rows
    fails = failed(plan)
    assert "controller.velocity" in fails and not any(c.startswith("motion.") for c in fails)
    assert "under the controller's interpolation" in fails["controller.velocity"].detail


def test_accelerations_that_make_the_quintic_swing(rated):
    plan = copy.deepcopy(rated)
    seg = segment(plan, "transit")
    a = np.array(seg["qdd"])
    a[1:-1] *= 25
    seg["qdd"] = a.tolist()
    fails = failed(plan)
    assert "controller.acceleration" in fails and not any(c.startswith("motion.") for c in fails)
    assert "[acceleration_limits]" in fails["controller.acceleration"].detail


def test_a_cubic_that_overshoots_into_the_table(made, rated):
    """The hand holds still at the grasp while the fingers close; a velocity at one row pointing the way the
    approach went down sends the cubic on into the table and the resting box, between rows that are all free."""
    plan = copy.deepcopy(rated)
    approach, grasp = segment(plan, "approach"), segment(plan, "grasp")
    down = np.array(approach["q"][-1]) - np.array(approach["q"][0])
    fingers = [plan["motion"]["joint_names"].index(n) for n in made.spec.arms["right"].gripper.finger_joints]
    down[fingers] = 0.0
    h = grasp["t"][1] - grasp["t"][0]
    v = np.array(grasp["qd"])
    v[1] += 1.5 * down / h / (4 / 27)          # the cubic after the row moves 4/27 v h: 1.5 times the approach on
    grasp["qd"] = v.tolist()
    fails = failed(plan)
    assert not any(c.startswith("motion.") for c in fails), fails
    assert "controller.robot_fixture_collision" in fails or "controller.object_robot_collision" in fails, fails
    assert any(c.startswith("controller.clearance.") for c in fails)
    first = fails.get("controller.robot_fixture_collision") or fails["controller.object_robot_collision"]
    assert first.segment == plan["motion"]["segments"].index(grasp)


def test_open_fingers_pushed_past_their_limit(made, rated):
    """Open fingers rest at their joint's upper limit; a velocity at a row of the approach overshoots it."""
    plan = copy.deepcopy(rated)
    seg = segment(plan, "approach")
    k = plan["motion"]["joint_names"].index(made.spec.arms["right"].gripper.finger_joints[0])
    joint = made.robot.model.joints[made.robot.model.getJointId(plan["motion"]["joint_names"][k])]
    assert seg["q"][5][k] == pytest.approx(made.robot.model.upperPositionLimit[joint.idx_q], abs=1e-6)
    v = np.array(seg["qd"])
    v[5, k] = 0.05
    seg["qd"] = v.tolist()
    fails = failed(plan)
    assert "controller.joint_limits" in fails and not any(c.startswith("motion.") for c in fails), fails


def test_holding_fingers_that_open_between_rows(made, rated):
    plan = copy.deepcopy(rated)
    seg = segment(plan, "transfer")
    k = plan["motion"]["joint_names"].index(made.spec.arms["right"].gripper.finger_joints[0])
    v = np.array(seg["qd"])
    v[4, k] = -0.05
    seg["qd"] = v.tolist()
    fails = failed(plan)
    assert "controller.fingers" in fails and not any(c.startswith("motion.") for c in fails), fails


def test_malformed_rates_exit_2(rated, tmp_path):
    plan = copy.deepcopy(rated)
    plan["motion"]["segments"][0]["qd"] = plan["motion"]["segments"][0]["qd"][:-1]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(plan))
    result = run_cli("check", path)
    assert result.returncode == 2 and result.stderr.startswith("Error: ") and "qd" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_the_cli_reports_the_controller_clearance(rated, tmp_path):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(rated))
    result = run_cli("check", path)
    assert result.returncode == 0, result.stdout
    report = json.loads(result.stdout)
    assert "controller_clearance" in report and "controller.velocity" in report["claims"]

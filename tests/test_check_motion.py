"""`dualarm check` sweeps the motion: a valid hand-built motion passes, and each claim of the contract's
motion section fails on a motion that breaks it (tests/check_motion_plan.py builds them)."""

import copy
import json

import numpy as np
import pytest

from check_motion_plan import ROOT, MotionPlan, description_with_accelerations
from dualarm_cli.check import check_plan
from dualarm_cli.poses import pose_to_json
from dualarm_cli.robot.ik import solve_ik


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    folder = tmp_path_factory.mktemp("motion")
    return MotionPlan(folder, description_with_accelerations(folder))


def claims(plan, **kw):
    return {f.claim for f in check_plan(plan, **kw).failures}


def segments(plan):
    return plan["motion"]["segments"]


def column(made, joint):
    return made.json["motion"]["joint_names"].index(joint)


def test_a_valid_motion_passes_every_claim(made):
    report = check_plan(made.json)
    assert report.ok, report.failures
    motion_claims = {"motion.form", "motion.time", "motion.continuity", "motion.initial", "motion.steps",
                     "motion.joint_limits", "motion.velocity", "motion.acceleration", "motion.fingers",
                     "motion.object_continuity", "motion.self_collision", "motion.robot_fixture_collision",
                     "motion.object_robot_collision", "motion.object_fixture_collision", "motion.two_hands",
                     "motion.retreated"}
    assert report.checked > 60
    assert any("swept at" in n for n in report.notes)
    assert report.used["acceleration_limits"] is True
    assert motion_claims <= set(report.judged)


def test_a_plan_without_motion_or_acceleration_limits_says_so(made, tmp_path):
    plan = copy.deepcopy(made.json)
    del plan["motion"]
    report = check_plan(plan)
    assert report.ok and any("no motion" in n for n in report.notes)
    bare = tmp_path / "baxter_bare.toml"           # baxter.toml without its [acceleration_limits] table
    bare.write_text((ROOT / "robots" / "baxter.toml").read_text().split("\n[acceleration_limits]")[0])
    plain = MotionPlan(tmp_path, description=bare)
    report = check_plan(plain.json)
    assert not any(f.claim == "motion.acceleration" for f in report.failures)
    assert any("acceleration" in n for n in report.notes) == (not report.used["acceleration_limits"])


def test_an_arm_through_the_head_is_a_self_collision(tmp_path):
    bad = MotionPlan(tmp_path, place_xy=(0.55, -0.15))      # the straight transfer swings the elbow into the head
    assert "motion.self_collision" in claims(bad.json)


def test_a_hand_through_the_table(made):
    """Before the pick, the left hand dips 2 cm into the table (left of the slot holder) and comes back."""
    T_world_tool = np.eye(4)
    T_world_tool[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T_world_tool[:3, 3] = [0.55, 0.35, -0.18 - 0.02]
    r = solve_ik(made.robot.arms["left"].chain, T_world_tool[None])
    assert r.ok[0]
    home = made.segments[0][3]
    dipped = home.copy()
    dipped[made.robot.arms["left"].q_index] = r.q[0]
    T_rest = made.segments[0][2]
    edited = [("transit", {}, T_rest, home, dipped), ("transit", {}, T_rest, dipped, home)] + made.segments
    plan = copy.deepcopy(made.json)
    plan["motion"] = made.motion(edited)
    report = check_plan(plan)
    failure = next(f for f in report.failures if f.claim == "motion.robot_fixture_collision")
    assert "table" in failure.detail and failure.segment in (0, 1)


def test_a_joint_beyond_its_limit_along_the_motion(made):
    plan = copy.deepcopy(made.json)
    j = column(made, "right_w1")
    high = float(made.robot.model.upperPositionLimit[made.robot.model.idx_qs[made.robot.model.getJointId("right_w1")]])
    rows = segments(plan)[0]["q"]
    for row in rows[len(rows) // 3: 2 * len(rows) // 3]:
        row[j] = max(row[j], high + 0.02)
    assert "motion.joint_limits" in claims(plan)


def test_a_carried_object_dragged_through_a_fixture(tmp_path):
    low = MotionPlan(tmp_path, place_xy=(0.55, -0.15), lift_by=0.05)   # 5 cm is too low over the cup holder
    report = check_plan(low.json)
    failure = next(f for f in report.failures if f.claim == "motion.object_fixture_collision")
    assert "cup_holder" in failure.detail and failure.segment == 4
    clearance = next(f for f in report.failures if f.claim == "motion.clearance.object_fixture")   # at contact
    assert "cup_holder and object touch" in clearance.detail and clearance.segment == 4
    assert report.clearance["object_fixture"]["clearance"] == 0.0


def test_a_hand_swept_through_the_resting_object(made):
    """Straight from home into the grasp with the fingers closed to 2 cm on the 3 cm box: a transit, so no finger
    may touch it."""
    squeezed = made.pick_q.copy()
    squeezed[made.robot.finger_index["right"]] = made.robot.finger_values("right", 0.02)[0]
    edited = [("transit", {}, made.segments[0][2], made.segments[0][3], squeezed)] + made.segments[3:]
    plan = copy.deepcopy(made.json)
    plan["motion"] = made.motion(edited)
    assert "motion.object_robot_collision" in claims(plan)


def test_fingers_at_the_wrong_width_while_holding(made):
    plan = copy.deepcopy(made.json)
    j = column(made, "r_gripper_l_finger_joint")
    for row in segments(plan)[4]["q"]:
        row[j] += 0.002
    got = claims(plan)
    assert "motion.fingers" in got


def test_a_velocity_over_the_limit(made):
    plan = copy.deepcopy(made.json)
    for seg in segments(plan):
        seg["t"] = [0.3 * t for t in seg["t"]]
    assert "motion.velocity" in claims(plan)


def test_an_acceleration_over_the_limit_only(made):
    plan = copy.deepcopy(made.json)
    for seg in segments(plan):
        seg["t"] = [0.6 * t for t in seg["t"]]     # peak speed 0.83 of the limits, peak acceleration 1.4 of them
    assert claims(plan) == {"motion.acceleration"}


def test_a_jump_between_rows(made):
    plan = copy.deepcopy(made.json)
    rows = segments(plan)[0]["q"]
    rows[len(rows) // 2][column(made, "right_s0")] += 0.3
    assert "motion.velocity" in claims(plan)
    plan = copy.deepcopy(made.json)
    segments(plan)[4]["q"][0][column(made, "right_e1")] += 0.05      # the transfer does not start where the lift ended
    assert "motion.continuity" in claims(plan)


def test_time_must_rise(made):
    plan = copy.deepcopy(made.json)
    t = segments(plan)[1]["t"]
    t[1], t[2] = t[2], t[1]
    assert "motion.time" in claims(plan)


def test_a_grasp_that_changes_while_held(made):
    plan = copy.deepcopy(made.json)
    T = np.diag([-1.0, 1.0, -1.0, 1.0])          # the top grasp turned half a turn about the tool's z
    segments(plan)[4]["holding"]["right"]["T_object_tool"] = pose_to_json(T)
    got = claims(plan)
    assert "motion.rigid" in got and "motion.object_continuity" in got


def test_two_hands_that_disagree_on_the_object(made):
    plan = copy.deepcopy(made.json)
    # the left hand (at home, fingers at 16 mm) claims to hold the object while the right lowers it
    segments(plan)[5]["holding"]["left"] = {"T_object_tool": pose_to_json(np.eye(4)), "width": 0.016}
    assert "motion.two_hands" in claims(plan)


def test_every_step_is_a_segment_boundary(made):
    plan = copy.deepcopy(made.json)
    plan["steps"][0]["q"]["head_pan"] += 0.01
    assert claims(plan) == {"motion.steps"}


def test_the_first_row_is_the_initial_configuration(made):
    assert claims(made.json, initial_q={"right_s0": 0.3}) == {"motion.initial"}
    plan = copy.deepcopy(made.json)
    plan["initial_q"] = {"right_s0": 0.08}        # the home value: recorded and right
    assert check_plan(plan).ok and check_plan(plan, initial_q={"right_s0": 0.08}).ok
    report = check_plan(plan, initial_q={"right_s0": 0.3})   # the user's --initial-q wins, and a note says so
    assert {f.claim for f in report.failures} == {"motion.initial"}
    assert any("--initial-q differs" in n and "right_s0" in n for n in report.notes)


def test_the_motion_ends_retreated(made):
    plan = copy.deepcopy(made.json)
    del segments(plan)[-1]                       # stop with the open fingers still around the box
    assert claims(plan) == {"motion.retreated"}


def test_malformed_motions(made):
    plan = copy.deepcopy(made.json)
    segments(plan)[2]["kind"] = "teleport"
    assert claims(plan) == {"motion.form"}
    plan = copy.deepcopy(made.json)
    plan["motion"]["joint_names"] = plan["motion"]["joint_names"][1:]
    assert claims(plan) == {"motion.form"}


def test_a_plan_motion_answer_is_checked_without_steps(made):
    doc = {"status": "ok", "robot": made.json["robot"], "scene": made.json["scene"],
           "motion": {"joint_names": made.json["motion"]["joint_names"],
                      "segments": [{k: v for k, v in segments(made.json)[0].items() if k != "object_pose"}]}}
    report = check_plan(doc)
    assert report.ok, report.failures
    assert any("without a plan" in n for n in report.notes)
    doc["motion"]["segments"][0]["t"] = [0.1 * t for t in doc["motion"]["segments"][0]["t"]]
    assert "motion.velocity" in claims(doc)


def test_cli_on_a_plan_with_motion(made, tmp_path, dualarm):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(made.json))
    r = dualarm("check", path)
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout)
    assert out["status"] == "valid" and out["contact_params"]["band"] == 0.0002
    r = dualarm("check", path, "--initial-q", '{"right_s0": 0.3}')
    assert r.returncode == 1 and json.loads(r.stdout)["failures"][0]["claim"] == "motion.initial"
    r = dualarm("check", path, "--initial-q", "{oops")
    assert r.returncode == 2 and "--initial-q" in r.stderr
    plan = copy.deepcopy(made.json)
    segments(plan)[3]["q"][2] = ["x"]
    path.write_text(json.dumps(plan))
    r = dualarm("check", path)
    assert r.returncode == 2 and "segments[3].q[2]" in r.stderr and "Traceback" not in r.stderr


"""`dualarm check`'s continuous clearance (docs/check.md, "Clearance"): a contact between two swept configurations
is found, each class is judged against the plan's or segment's margin, an older plan gets a note, and the bound on
how far a shape moves holds.

The pebble: a 3 mm sphere placed beside the right finger tip's collision cylinder where the tip passes it during a
0.01 rad turn of the right arm's joints (two rows, so check's 0.01 rad sweep samples only them). Its placement comes from the
planner's pinocchio model and the URDF's <collision> element read here, and the tip's distance to it along the
motion from the cylinder's geometry in numpy: no code of dualarm check.
"""

import copy
import json
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import trimesh

from check_motion_plan import MotionPlan, description_with_accelerations
from dualarm_cli.check import check_plan
from dualarm_cli.check.classes import CLASSES
from dualarm_cli.check.robot import CheckRobot
from dualarm_cli.params import CheckParams
from dualarm_cli.poses import pose_to_json

TIP = "r_gripper_r_finger_tip"
PEBBLE = 0.003          # m: the pebble's radius (meshes must be 5 mm across)
TURN = 0.01             # rad of right_s0 between the motion's two rows
AT = 0.3                # the tip passes the pebble nearest 0.3 of the way: 0.003 rad, off the 0.002 and 0.005 grids


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    folder = tmp_path_factory.mktemp("clearance")
    return MotionPlan(folder, description_with_accelerations(folder))


def tip_cylinder(made):
    """(T_link_cylinder (4, 4), radius, length) of the tip's collision cylinder, from the URDF."""
    link = next(lk for lk in ET.parse(made.spec.urdf).getroot().iter("link") if lk.get("name") == TIP)
    col = link.find("collision")
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(*[float(v) for v in col.find("origin").get("rpy").split()])
    T[:3, 3] = [float(v) for v in col.find("origin").get("xyz").split()]
    cyl = col.find("geometry/cylinder")
    return T, float(cyl.get("radius")), float(cyl.get("length"))


def cylinder_pose(made, q):
    model = made.robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(TIP)].homogeneous @ tip_cylinder(made)[0]


def rows(made):
    """The two rows: the right hand 6 cm above the box, fingers open, then every right arm joint turned by TURN with
    the sign that moves the tip fastest (from its Jacobian): the tip moves about 2.3 cm."""
    model = made.robot.model
    qa = made.segments[1][3].copy()
    J = pin.computeFrameJacobian(model, model.createData(), qa, model.getFrameId(TIP), pin.LOCAL_WORLD_ALIGNED)[:3]
    arm = [model.idx_qs[model.getJointId(n)] for n in made.spec.arms["right"].joints]
    direction = J[:, arm[0]]
    for _ in range(3):
        dq = np.zeros(model.nq)
        dq[arm] = TURN * np.sign(J[:, arm].T @ direction)
        direction = J @ dq
    return qa, qa + dq


def tip_distance(made, q, centre):
    """The distance (m) from the tip's cylinder to a sphere of PEBBLE at ``centre``, the sphere beside its side."""
    T = cylinder_pose(made, q)
    _, radius, length = tip_cylinder(made)
    p = T[:3, :3].T @ (centre - T[:3, 3])
    assert abs(p[2]) < length / 2                    # beside the side, not past an end
    return float(np.hypot(p[0], p[1]) - radius - PEBBLE)


def pebble_centre(made, clearance):
    """Where the pebble is ``clearance`` m from the tip at AT of the turn (negative: that deep in it), on the side of
    the cylinder's y (where it stands out of the finger's own box) and square to its motion, 6 mm from the tip's
    free end."""
    qa, qb = rows(made)
    T = cylinder_pose(made, qa + AT * (qb - qa))
    axis, centre = T[:3, 2], T[:3, 3]
    v = cylinder_pose(made, qb)[:3, 3] - cylinder_pose(made, qa)[:3, 3]
    n = np.cross(axis, v)
    n /= np.linalg.norm(n)
    if np.dot(n, T[:3, 1]) < 0:                     # the cylinder sits off the finger's own box towards its y
        n = -n
    _, radius, length = tip_cylinder(made)
    return centre + axis * (length / 2 - 0.006) + n * (radius + PEBBLE + clearance)   # near the tip's free end


def motion_document(made, folder, clearance, margins=None, segment_margins=None, kind="transit"):
    """A plan-motion answer: one segment (a transit unless ``kind``) of two rows past the pebble, a fixture."""
    centre = pebble_centre(made, clearance)
    path = folder / f"pebble_{clearance:+.5f}.stl"
    trimesh.creation.icosphere(4, PEBBLE).export(path)
    T = np.eye(4)
    T[:3, 3] = centre
    qa, qb = rows(made)
    seg = {"kind": kind, "holding": {}, "t": [0.0, 1.0], "q": [qa.tolist(), qb.tolist()]}
    if segment_margins is not None:
        seg["margins"], seg["margins_why"] = segment_margins, "the test's own"
    doc = {"status": "ok", "robot": made.json["robot"],
           "scene": {"fixtures": made.json["scene"]["fixtures"] + [
               {"name": "pebble", "mesh": str(path), "scale": 1.0, "pose": pose_to_json(T)}]},
           "initial_q": dict(zip(made.names, qa.tolist())),
           "motion": {"joint_names": list(made.names), "segments": [seg]}}
    if margins is not None:
        doc["margins"] = margins
    return doc, centre


def failure(report, claim):
    return next((f for f in report.failures if f.claim == claim), None)


def test_a_contact_between_two_rows_is_found(made, tmp_path):
    """0.1 mm deep at 0.003 rad: the rows clear it, and so does every sample every 0.002 or 0.005 rad; 0.001 sees it."""
    doc, centre = motion_document(made, tmp_path, -1e-4)
    qa, qb = rows(made)
    along = lambda step: [tip_distance(made, qa + u * (qb - qa), centre) for u in np.arange(0, 1 + 1e-9, step / TURN)]  # noqa: E731
    assert min(along(0.002)) > 0 and min(along(0.005)) > 0 and min(along(TURN)) > 0
    assert min(along(0.001)) == pytest.approx(-1e-4, abs=2e-6)
    report = check_plan(doc)
    assert not failure(report, "motion.robot_fixture_collision")       # the 0.01 rad sweep steps over it
    bad = failure(report, "motion.clearance.robot_fixture")
    assert bad is not None and bad.segment == 0, report.failures
    assert "pebble" in bad.detail and TIP in bad.detail and "touch or overlap" in bad.detail
    t = float(bad.detail.split("t = ")[1].split(" s")[0])
    assert abs(t - AT) < 0.2                                           # the motion's one second: t is u
    assert report.clearance["robot_fixture"]["verdict"] == "below"
    assert report.clearance["robot_fixture"]["clearance"] == 0.0
    far, _ = motion_document(made, tmp_path, 2e-4)                     # 0.2 mm away: proved free, and measured
    report = check_plan(far)
    assert report.ok, report.failures
    nearest = report.clearance["robot_fixture"]
    assert nearest["verdict"] == "proved" and nearest["shapes"] == [f"{TIP}/0", "pebble"]
    assert nearest["clearance"] == pytest.approx(2e-4, abs=1e-5) and 0 < nearest["lower_bound"] <= nearest["clearance"]
    coarse = check_plan(far, params=CheckParams(clearance_floor=0.006))  # halved once: too coarse to prove 0.2 mm
    bad = failure(coarse, "motion.clearance.robot_fixture")
    assert bad is not None and bad.detail.startswith("not proved") and "pebble" in bad.detail
    assert coarse.clearance["robot_fixture"]["verdict"] == "not proved"


def margins(robot_fixture):
    return {c: (robot_fixture if c == "robot_fixture" else 0.0) for c in CLASSES}


def test_a_clearance_of_5_mm_passes_a_3_mm_margin_and_fails_a_10_mm_one(made, tmp_path):
    doc, _ = motion_document(made, tmp_path, 0.005, margins(0.003))
    report = check_plan(doc)
    assert report.ok, report.failures
    nearest = report.clearance["robot_fixture"]
    assert nearest["clearance"] == pytest.approx(0.005, abs=5e-5) and nearest["margin"] == 0.003
    assert nearest["shapes"] == [f"{TIP}/0", "pebble"] and nearest["segment"] == 0
    assert abs(nearest["t"] - AT) < 0.05 and nearest["lower_bound"] >= 0.003
    assert not any("records no margins" in n for n in report.notes)
    doc["margins"] = margins(0.010)
    report = check_plan(doc)
    bad = failure(report, "motion.clearance.robot_fixture")
    # the controller moves on the same line here (two rows at rest): its clearance fails the same way
    assert [f.claim for f in report.failures] == ["motion.clearance.robot_fixture", "controller.clearance.robot_fixture"]
    assert bad.segment == 0 and "pebble" in bad.detail and "robot_fixture margin 10 mm" in bad.detail
    assert report.clearance["robot_fixture"]["verdict"] == "below"
    # the segment's own tighter margin wins over the plan's
    doc, _ = motion_document(made, tmp_path, 0.005, margins(0.010), segment_margins={"robot_fixture": 0.003})
    assert check_plan(doc).ok


def test_a_plan_without_margins_is_judged_at_contact_and_says_so(made):
    report = check_plan(made.json)
    assert report.ok, report.failures
    assert any("records no margins" in n and "against 0" in n for n in report.notes)
    judged = {c for c, v in report.clearance.items() if v is not None}
    assert judged == set(CLASSES) - {"hand_hand"}                     # one arm: no handover
    assert {f"motion.clearance.{c}" for c in judged} <= set(report.judged)


def test_every_class_fails_above_its_clearance(made):
    """Margins a tenth below each class's smallest clearance (or its proved bound, where no pair came within 2 cm)
    pass; a tenth above fail exactly the classes, each naming two shapes of the class (arm_arm: 1 m, the left arm
    waiting at home; object_fixture, carried 10 cm above the table: test_check_motion.py's object through the cup holder)."""
    base = {c: v for c, v in check_plan(made.json).clearance.items() if v is not None}
    assert set(base) == set(CLASSES) - {"hand_hand"}
    assert base["arm_arm"]["clearance"] is None and base["arm_arm"]["lower_bound"] > 0.02   # the left arm stays home
    plan = copy.deepcopy(made.json)
    plan["margins"] = {c: 0.9 * (v["clearance"] or v["lower_bound"]) for c, v in base.items()}
    report = check_plan(plan)
    assert report.ok, report.failures
    plan["margins"].update({c: 1.1 * v["clearance"] for c, v in base.items() if v["clearance"]}, arm_arm=1.0)
    report = check_plan(plan)
    assert {f.claim for f in report.failures} == {f"{judge}.clearance.{c}" for c in set(base) - {"object_fixture"}
                                                  for judge in ("motion", "controller")}   # smoothstep rows: one path
    names = {c: v["shapes"] for c, v in report.clearance.items() if v is not None}
    fixtures = {f["name"] for f in made.json["scene"]["fixtures"]}
    assert names["robot_fixture"][1] in fixtures and names["hand_fixture_near"][1] in fixtures
    assert names["fingers_object"][1] == "object" and names["robot_object"][1] == "object"
    assert all(n.startswith(("right", "r_")) for n in names["fingers_object"][:1] + names["hand_fixture_near"][:1])
    sides = {"left" if n.startswith(("left", "l_")) else "right" if n.startswith(("right", "r_")) else None
             for n in names["arm_arm"]}
    assert sides == {"left", "right"}


def test_grippers_are_hand_hand_only_at_a_handover(made, tmp_path):
    """The same two rows as a handover segment: the grippers are judged as hand_hand (a 1 m margin fails it, naming
    a shape of each gripper); as a transit, they are arm_arm and hand_hand is not judged."""
    doc, _ = motion_document(made, tmp_path, 0.005, {**margins(0.003), "hand_hand": 1.0}, kind="handover")
    report = check_plan(doc)
    assert [f.claim for f in report.failures] == ["motion.clearance.hand_hand", "controller.clearance.hand_hand"]
    shapes = report.clearance["hand_hand"]["shapes"]
    grippers = ("l_gripper", "left_gripper", "left_hand", "left_wrist", "r_gripper", "right_gripper", "right_hand",
                "right_wrist")
    assert all(n.startswith(grippers) for n in shapes) and {n[0] for n in shapes} == {"l", "r"}
    doc, _ = motion_document(made, tmp_path, 0.005, {**margins(0.003), "hand_hand": 1.0})
    report = check_plan(doc)
    assert report.ok and report.clearance["hand_hand"] is None and report.clearance["arm_arm"] is not None


def test_each_arm_of_a_concurrent_piece_is_judged_by_its_own_task(made, tmp_path, dualarm):
    """The tip passes the pebble 5 mm off, the plan's robot_fixture margin 10 mm, hand_fixture_near 3 mm. As an
    approach (the object resting) the right gripper is hand_fixture_near and passes. The same rows as a piece where
    both arms move, the left approaching and the right only passing through (``tasks``, docs/contract.md): the right
    gripper's transit keeps robot_fixture and fails. Judged by the piece's kind alone (before), it passed."""
    plan_margins = {**margins(0.010), "hand_fixture_near": 0.003}
    doc, _ = motion_document(made, tmp_path, 0.005, plan_margins, kind="approach")
    report = check_plan(doc)
    assert report.ok, report.failures
    assert report.clearance["hand_fixture_near"]["shapes"][0].startswith("r_gripper")
    doc["motion"]["segments"][0].update(arms=["right", "left"], tasks={"right": "transit", "left": "approach"})
    report = check_plan(doc)
    assert [f.claim for f in report.failures] == ["motion.clearance.robot_fixture", "controller.clearance.robot_fixture"]
    assert "pebble" in failure(report, "motion.clearance.robot_fixture").detail
    assert report.clearance["robot_fixture"]["shapes"] == [TIP + "/0", "pebble"]
    doc["motion"]["segments"][0]["tasks"] = {"right": "approach", "left": "transit"}     # the right arm's own approach
    assert check_plan(doc).ok
    doc["motion"]["segments"][0]["tasks"] = {"right": "hover"}
    path = tmp_path / "tasks.json"
    path.write_text(json.dumps(doc))
    r = dualarm("check", path)
    assert r.returncode == 1 and "motion.form" in r.stdout and "'hover'" in r.stdout
    doc["motion"]["segments"][0]["tasks"] = {"middle": "transit"}
    path.write_text(json.dumps(doc))
    r = dualarm("check", path)
    assert r.returncode == 2 and "segments[0].tasks" in r.stderr and "middle" in r.stderr and "Traceback" not in r.stderr


def test_margins_are_read_strictly(made, tmp_path, dualarm):
    doc, _ = motion_document(made, tmp_path, 0.005, {"robot_fixture": -0.001})
    path = tmp_path / "motion.json"
    path.write_text(json.dumps(doc))
    r = dualarm("check", path)
    assert r.returncode == 2 and "margins.robot_fixture" in r.stderr and "Traceback" not in r.stderr
    doc["margins"] = {"robot_fixtures": 0.01}                         # a misspelt class: judged at 0 and said
    report = check_plan(doc)
    assert report.ok and any("unknown classes ['robot_fixtures']" in n for n in report.notes)
    assert any("lack" in n and "robot_fixture" in n for n in report.notes)


def test_cli_reports_the_smallest_clearance_per_class(made, tmp_path, dualarm):
    doc, _ = motion_document(made, tmp_path, 0.005, margins(0.010))
    path = tmp_path / "motion.json"
    path.write_text(json.dumps(doc))
    r = dualarm("check", path)
    assert r.returncode == 1, r.stdout + r.stderr
    out = json.loads(r.stdout)
    assert out["failures"][0]["claim"] == "motion.clearance.robot_fixture" and out["failures"][0]["segment"] == 0
    near = out["clearance"]["robot_fixture"]
    assert near["shapes"] == [f"{TIP}/0", "pebble"] and near["clearance"] == pytest.approx(0.005, abs=5e-5)
    assert set(out["clearance"]) == set(CLASSES) and out["clearance"]["robot_object"] is None   # no object
    doc["margins"] = margins(0.003)
    path.write_text(json.dumps(doc))
    r = dualarm("check", path)
    assert r.returncode == 0 and json.loads(r.stdout)["clearance"]["robot_fixture"]["verdict"] == "proved"


def test_no_point_of_a_shape_moves_farther_than_its_reach(made):
    """Random joint steps of 0.05 rad from random configurations: every vertex (or box corner) of every collision
    shape, placed by the planner's pinocchio model, moves at most ``reach @ |dq|``."""
    robot = CheckRobot(made.spec, made.spec.package_dirs)
    model = made.robot.model
    data = model.createData()
    rng = np.random.default_rng(3)
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    worst = 0.0
    for _ in range(40):
        qa = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        dq = rng.normal(size=model.nq) * 0.05
        placed = []
        for q in (qa, qa + dq):
            pin.framesForwardKinematics(model, data, q)
            placed.append([data.oMf[model.getFrameId(s.link)].homogeneous @ s.T_link_shape for s in robot.shapes])
        for k in range(len(robot.shapes)):
            local = robot.box_center[k] + corners * robot.box_half[k]
            a, b = (T[k][:3, :3] @ local.T + T[k][:3, 3:] for T in placed)
            moved, bound = float(np.max(np.linalg.norm(a - b, axis=0))), float(robot.reach[k] @ np.abs(dq))
            assert moved <= bound * (1 + 1e-9) + 1e-12, robot.shapes[k].name      # the torso's shapes: 0 <= 0
            worst = max(worst, moved / bound if bound else 0.0)
    assert worst > 0.3                     # and not a bound so loose that it would say nothing

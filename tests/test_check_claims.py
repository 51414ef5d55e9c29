"""Every claim of `dualarm check` fails once, on a real plan edited to break exactly that claim; and where the
checker and the planner would disagree, physics decides.

The real plan: the demo's part (L-bracket) from the right side of the table into the tray, planned by
`plan-pickplace` on a small database (tests/conftest.py's --params)."""

import copy
import json

import numpy as np
import pytest
import trimesh

from check_motion_plan import HALF, TABLE_TOP, box_cell, resting, top_grasp
from conftest import DEMO_SCENE, ROOT, run_cli, tray_db
from dualarm_cli.check import check_plan
from dualarm_cli.check.cell import Cell, Tally
from dualarm_cli.check.contact import equilibrium, resting_contact
from dualarm_cli.check.document import read_document
from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.io.scene import load_scene
from dualarm_cli.contract.plan import ObjectRef, Plan, RobotRef, Step
from dualarm_cli.motion.records import Grip
from dualarm_cli.poses import pose_from_json
from dualarm_cli.robot.collision import CollisionChecker, scene_obstacles
from dualarm_cli.robot.ik import solve_ik
from dualarm_cli.robot.model import load_robot


@pytest.fixture(scope="module")
def real(tmp_path_factory, small_bracket):
    dualarm = run_cli
    db, tray = small_bracket, tray_db(tmp_path_factory)     # conftest's small build, its tray built once a run
    place = dualarm("plan-place", "--object-db", db, "--env-db", tray, "--env-pose", "0.65,0.65,-0.18,0,0,0,1",
                    "--point", "0,0,0.01", "--top", "1")
    # forced: the claims below need a put-down (regrasp_place) step
    r = dualarm("plan-pickplace", "--object-db", db, "--scene", DEMO_SCENE, "--start", "0.7,-0.7,-0.1499,0,0,0,1",
                "--goal", "-", "--strategy", "place-regrasp", "--time-limit", "60", input=place.stdout)
    assert r.returncode == 0, r.stderr
    plan = json.loads(r.stdout)
    spec = load_robot_spec("baxter")
    return plan, spec, load_robot(spec)


def failed(plan, **kw):
    return {(f.step, f.claim) for f in check_plan(plan, **kw).failures}


def test_the_real_plan_passes(real):
    plan = real[0]
    report = check_plan(plan, scene=DEMO_SCENE)
    assert report.ok, report.failures
    assert {"robot_description", "scene", "start", "goal", "com", "mass", "complete_q", "joint_limits", "fingers",
            "self_collision", "robot_fixture_collision", "object_robot_collision", "object_fixture_collision",
            "grasp_continuity", "payload", "stable"} <= set(report.judged)
    assert any(c.startswith("fk.") for c in report.judged)


def edited(real, edit):
    """The real plan with one edit of its steps; its motion (made for the unedited steps) is left out."""
    plan = copy.deepcopy(real[0])
    plan.pop("motion", None)
    edit(plan)
    return plan


def test_a_wrong_robot_description(real):
    plan = edited(real, lambda p: p["robot"]["tool_frames"].update(right="right_hand"))
    assert failed(plan) == {(None, "robot_description")}
    plan = edited(real, lambda p: p["robot"].update(description=str(ROOT / "robots" / "dual_panda.toml")))
    assert (None, "robot_description") in failed(plan)


def test_a_missing_or_moved_fixture_against_the_users_scene(real):
    # leave out the fixture farthest from every object pose of the plan (the object rests on none of it)
    where = np.array([s["object_pose"]["xyz"] for s in real[0]["steps"]])
    far = max(real[0]["scene"]["fixtures"],
              key=lambda f: np.linalg.norm(where - np.array(f["pose"]["xyz"]), axis=1).min())["name"]
    plan = edited(real, lambda p: p["scene"].update(fixtures=[f for f in p["scene"]["fixtures"] if f["name"] != far]))
    assert check_plan(plan).ok                      # judged on its own fixtures, the plan holds...
    assert failed(plan, scene=DEMO_SCENE) == {(None, "scene")}     # ...but it is not the user's cell

    def move(p):
        cup = next(f for f in p["scene"]["fixtures"] if f["name"] == "cup_holder")
        cup["pose"]["xyz"][0] += 0.01
    report = check_plan(edited(real, move), scene=DEMO_SCENE)
    assert {f.claim for f in report.failures} == {"scene"} and "cup_holder" in report.failures[0].detail


def test_start_and_goal(real):
    assert failed(edited(real, lambda p: p["start"]["xyz"].__setitem__(0, p["start"]["xyz"][0] + 0.005))) == \
        {(0, "start")}
    assert (None, "goal") in failed(edited(real, lambda p: p["goal"]["xyz"].__setitem__(2, p["goal"]["xyz"][2] + 0.005)))


def test_a_missing_joint_and_a_joint_beyond_its_limit(real):
    robot = real[2]
    assert failed(edited(real, lambda p: p["steps"][1]["q"].pop("head_pan"))) == {(1, "complete_q")}
    high = float(robot.model.upperPositionLimit[robot.model.idx_qs[robot.model.getJointId("left_w2")]])
    assert (0, "joint_limits") in failed(edited(real, lambda p: p["steps"][0]["q"].update(left_w2=high + 0.05)))


def test_fingers_at_the_wrong_width(real):
    plan = real[0]
    side = next(iter(plan["steps"][0]["holding"]))
    joint = real[1].arms[side].gripper.finger_joints[0]
    got = failed(edited(real, lambda p: p["steps"][0]["q"].update({joint: p["steps"][0]["q"][joint] - 0.002})))
    assert (0, "fingers") in got and all(k == 0 and c in ("fingers", "object_robot_collision") for k, c in got)


def test_forward_kinematics_of_the_holding_tool(real):
    side = next(iter(real[0]["steps"][0]["holding"]))
    joint = f"{side}_w1"
    got = failed(edited(real, lambda p: p["steps"][0]["q"].update({joint: p["steps"][0]["q"][joint] + 0.05})))
    assert (0, f"fk.{side}") in got


def _idle_arm_where(real, step_index, want, seed=0, tries=4000):
    """A configuration of the arm that does not hold at ``step_index`` where the planner's own coal checker sees
    collisions in the group ``want`` only ("self" or "object"): an independent witness of the violation."""
    plan, spec, robot = real
    step = plan["steps"][step_index]
    holding = tuple(step["holding"])
    idle = next(s for s in ("right", "left") if s not in holding)
    mesh = trimesh.load(plan["object"]["mesh"], force="mesh")
    checker = CollisionChecker(robot, scene_obstacles(load_scene(DEMO_SCENE)), (mesh.vertices, mesh.faces))
    T = pose_from_json(step["object_pose"])
    q0 = np.array([step["q"][n] for n in robot.joint_names()])
    arm = robot.arms[idle]
    rng = np.random.default_rng(seed)
    for _ in range(tries):
        q = q0.copy()
        q[arm.q_index] = rng.uniform(arm.lower, arm.upper)
        groups = {"self": checker.collides(q[None], robot=True, fixtures=False)[0],
                  "fixture": checker.collides(q[None], robot=False, fixtures=True)[0],
                  "object": checker.collides(q[None], T, holding=holding, robot=False, fixtures=False,
                                             object_fixtures=False)[0]}
        if groups[want] and not any(v for k, v in groups.items() if k != want):
            return idle, dict(zip(robot.joint_names(), q))
    pytest.skip(f"no {want}-only configuration found")


def test_a_self_collision(real):
    _, q = _idle_arm_where(real, 0, "self")
    assert failed(edited(real, lambda p: p["steps"][0].update(q=q))) == {(0, "self_collision")}


def test_a_link_in_the_object(real):
    """The idle arm's hand pushed into the object where it is put down: IK puts its tool at the object's centre."""
    plan, spec, robot = real
    k = next(i for i, s in enumerate(plan["steps"]) if s["name"] == "regrasp_place")
    step = plan["steps"][k]
    idle = next(s for s in ("right", "left") if s not in step["holding"])
    T_world_object = pose_from_json(step["object_pose"])
    tools = []
    for yaw in np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False):     # the tool pointing down, turned about z
        c, s_ = np.cos(yaw), np.sin(yaw)
        T = np.eye(4)
        T[:3, :3] = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = T_world_object[:3, 3] + [0.0, 0.0, 0.01]
        tools.append(T)
    r = solve_ik(robot.arms[idle].chain, np.array(tools))
    assert r.ok.any()
    q = dict(step["q"])
    q.update(zip(robot.spec.arms[idle].joints, r.q[int(np.argmax(r.ok))]))
    assert (k, "object_robot_collision") in failed(edited(real, lambda p: p["steps"][k].update(q=q)))


def test_payload_mass_and_centre_of_mass(real, tmp_path):
    weak = tmp_path / "weak_baxter.toml"
    weak.write_text((ROOT / "robots" / "baxter.toml").read_text().replace("payload_kg = 2.2", "payload_kg = 0.001"))
    got = failed(edited(real, lambda p: p["robot"].update(description=str(weak))))
    assert got and {c for _, c in got} == {"payload"}
    assert failed(edited(real, lambda p: p["object"].update(mass=1e-7))) == {(None, "mass")}
    heavy = check_plan(edited(real, lambda p: p["object"].update(mass=3.0)))     # 3 kg in 72 cm^3: only a note
    assert {f.claim for f in heavy.failures} == {"payload"} and any("denser than any solid" in n for n in heavy.notes)
    assert failed(edited(real, lambda p: p["object"]["com"].__setitem__(0, p["object"]["com"][0] + 0.005))) == \
        {(None, "com")}


# --- the hand-built box plans: resting contact and stability ------------------------------------------------

@pytest.fixture(scope="module")
def box(tmp_path_factory):
    return box_cell(tmp_path_factory.mktemp("box"))


def box_plan(box, T_goal):
    spec, robot, scene, path = box
    steps = []
    for name, T in (("pick", resting(0.65, -0.45)), ("place", T_goal)):
        r = solve_ik(robot.arms["right"].chain, (T @ top_grasp())[None])
        assert r.ok[0]
        q = robot.configuration({"right": r.q}, {"right": 0.03}, n=1)[0]
        steps.append(Step(name, T, {"right": Grip(top_grasp(), 0.03)}, dict(zip(robot.joint_names(), q))))
    return Plan("right", RobotRef.from_spec(spec), ObjectRef(path, 1.0, 0.1, np.zeros(3)), scene.fixtures,
                steps[0].T_world_object, T_goal, tuple(steps), {}).to_json()


def on_table(R, x, y, gap):
    """The box turned by ``R`` with its lowest point ``gap`` above the table top (negative: sunk)."""
    corners = trimesh.bounds.corners(np.array([-HALF, HALF])) @ R.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = [x, y, TABLE_TOP + gap - corners[:, 2].min()]
    return T


def test_resting_contact_is_allowed_up_to_the_sink_allowance(box):
    assert check_plan(box_plan(box, on_table(np.eye(3), 0.55, -0.15, 0.0))).ok         # exactly touching
    assert check_plan(box_plan(box, on_table(np.eye(3), 0.55, -0.15, -0.0015))).ok     # 1.5 mm into the table
    report = check_plan(box_plan(box, on_table(np.eye(3), 0.55, -0.15, -0.003)))       # 3 mm: too deep
    failure = next(f for f in report.failures if f.claim == "object_fixture_collision")
    assert failure.step == 1 and "3.000 mm" in failure.detail and "table" in failure.detail
    tight = box_plan(box, on_table(np.eye(3), 0.55, -0.15, -0.0015))
    tight["contact_params"] = {"friction": 0.5, "sink_allowance": 0.001, "band": 0.0002}
    assert (1, "object_fixture_collision") in failed(tight)


def test_an_object_that_topples(box):
    """Stood on one bottom edge, tilted 0.3 rad: its centre of mass is 5.5 mm beside the edge it rests on, so
    gravity turns it (about the edge no contact force has a lever arm)."""
    tilt = trimesh.transformations.rotation_matrix(0.3, [1, 0, 0])[:3, :3]
    assert failed(box_plan(box, on_table(tilt, 0.55, -0.15, 0.0))) == {(None, "stable")}


def test_checker_equilibrium_matches_statics(box):
    """The support is the touching set: an overhanging box stays while its centre of mass is over the table
    (x = 1.195 m: 2 of its 3 cm on the table, which ends at x = 1.20) and falls when it is not (x = 1.21)."""
    spec, robot, scene, path = box
    plan = box_plan(box, on_table(np.eye(3), 0.55, -0.15, 0.0))
    cell = Cell(read_document(plan), Tally())
    size = float(np.linalg.norm(2 * HALF))
    for x, stays in ((1.195, True), (1.21, False)):
        T = on_table(np.eye(3), x, 0.0, 0.0)
        rest = resting_contact(cell.world, T, 0.0002)
        assert rest.fixtures == ("table",) and abs(rest.gap) < 1e-9
        assert np.all(rest.points[:, 0] <= 1.20 + 0.0002)          # no support beyond the table's edge (and its band)
        residual = equilibrium(rest.points, rest.normals, T[:3, 3], 0.5, size)
        assert (residual < 1e-6) == stays
    # friction decides on a slope: a box on a plane tilted 0.4 rad (tan 0.42) slides with mu 0.3, stays with 0.5
    T = on_table(np.eye(3), 0.55, -0.15, 0.0)
    rest = resting_contact(cell.world, T, 0.0002)
    R = trimesh.transformations.rotation_matrix(0.4, [1, 0, 0])[:3, :3]
    points, normals = rest.points @ R.T, rest.normals @ R.T
    com = R @ T[:3, 3]
    assert equilibrium(points, normals, com, 0.5, size) < 1e-6
    assert equilibrium(points, normals, com, 0.3, size) > 1e-3


def test_coal_and_python_fcl_disagree_at_half_a_micrometre(box):
    """A box 0.5 um above the table. By construction (and by both libraries' distance queries) it does not touch.
    The planner's coal collision test reports a collision (coal's narrow phase has a tolerance), python-fcl none:
    python-fcl is right. The checker, on python-fcl, calls the object clear; the planner is only conservative."""
    spec, robot, scene, path = box
    T = on_table(np.eye(3), 0.55, -0.15, 5e-7)
    mesh = trimesh.load(path, force="mesh")
    planner = CollisionChecker(robot, scene_obstacles(scene), (mesh.vertices, mesh.faces))
    q = robot.q_home[None]
    assert planner.collides(q, T, holding=(), robot=False, fixtures=False)[0]           # coal: in collision
    cell = Cell(read_document(box_plan(box, on_table(np.eye(3), 0.55, -0.15, 0.0))), Tally())
    cell.world.place_object(T)
    table = [b.name for b in cell.world.fixtures].index("table")
    assert table not in cell.world.object_fixture_collisions()                            # python-fcl: clear
    assert cell.world.object_fixture_distance(table) == pytest.approx(5e-7, abs=1e-9)    # and 0.5 um apart
    placed = mesh.copy()
    placed.apply_transform(T)
    assert placed.vertices[:, 2].min() - TABLE_TOP == pytest.approx(5e-7, abs=1e-9)    # the truth, by construction

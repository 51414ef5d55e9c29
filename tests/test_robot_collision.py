"""Batched collision checks agree with direct coal queries, and detect what physically touches:
a hand pushed into the table, an object squeezed by fingers that do not hold it, the two hands."""

import coal
import numpy as np
import pinocchio as pin
import pytest
import trimesh

from dualarm_cli.io.robotfile import SIDES, load_robot_spec
from dualarm_cli.io.scene import load_scene
from dualarm_cli.robot.collision import CollisionChecker, Obstacle, scene_obstacles
from dualarm_cli.robot.hand import FreeHands
from dualarm_cli.robot.kinematics import fk
from dualarm_cli.robot.model import load_robot
from conftest import DEMO_SCENE

BOX = trimesh.creation.box((0.04, 0.04, 0.04))


@pytest.fixture(scope="module", params=["baxter", "dual_panda"])
def robot(request):
    return load_robot(load_robot_spec(request.param))


def table_at(z):
    slab = trimesh.creation.box((1.0, 1.6, 0.05))
    T = np.eye(4)
    T[:3, 3] = [0.8, 0.0, z - 0.025]
    return Obstacle("table", slab.vertices, slab.faces, T)


def random_postures(robot, n, seed):
    rng = np.random.default_rng(seed)
    q_arm = {s: rng.uniform(robot.arms[s].lower, robot.arms[s].upper, (n, 7)) for s in SIDES}
    width = {s: rng.uniform(robot.spec.arms[s].gripper.min_width, robot.spec.arms[s].gripper.max_width, n)
             for s in SIDES}
    return q_arm, robot.configuration(q_arm, width)


def direct(checker, q_ext, mask):
    """Collision by coal, pair by pair, at placements from pinocchio's forward kinematics."""
    gm = checker.geometry_model
    gd, data = gm.createData(), checker.model.createData()
    pairs = [(p.first, p.second) for p in gm.collisionPairs]
    out = []
    for qk in q_ext:
        pin.updateGeometryPlacements(checker.model, data, gm, gd, qk)
        hit = False
        for k in np.flatnonzero(mask):
            a, b = pairs[k]
            result = coal.CollisionResult()
            coal.collide(gm.geometryObjects[a].geometry, coal.Transform3s(gd.oMg[a]),
                         gm.geometryObjects[b].geometry, coal.Transform3s(gd.oMg[b]), coal.CollisionRequest(), result)
            if result.isCollision():
                hit = True
                break
        out.append(hit)
    return np.array(out)


def test_batched_checks_agree_with_direct_coal_queries(robot):
    fixtures = scene_obstacles(load_scene(DEMO_SCENE)) if robot.spec.name == "baxter" else (table_at(0.0),)
    checker = CollisionChecker(robot, fixtures, (BOX.vertices, BOX.faces), threads=2)
    q_arm, q = random_postures(robot, 300, 0)
    T_tool_object = np.eye(4)
    T_tool_object[:3, 3] = [0.0, 0.0, 0.03]
    T_world_object = robot.tool_pose("right", q) @ T_tool_object
    np.testing.assert_allclose(T_world_object, fk(robot.arms["right"].chain, q_arm["right"]) @ T_tool_object)
    cases = [dict(holding=("right",)), dict(robot=False), dict(hands_only=True)]
    for case in cases:
        mask = checker.pair_mask(**case)
        got = checker.collides_masked(q, mask, T_world_object)
        expected = direct(checker, checker.full_configuration(q, T_world_object), mask)
        assert np.array_equal(got, expected), case
        assert 0 < got.sum() < len(got) or case.get("hands_only"), case  # the sample mixes both outcomes


def test_a_free_hand_hits_a_fixture_exactly_where_the_robot_hand_does(robot):
    # the hand alone at the tool pose (no IK) against the whole robot at postures whose tool is there (FK)
    fixtures = scene_obstacles(load_scene(DEMO_SCENE)) if robot.spec.name == "baxter" else (table_at(0.0),)
    checker = CollisionChecker(robot, fixtures)
    hands = FreeHands(robot, fixtures)
    gm, labels = checker.geometry_model, checker.pair_labels
    q_arm, q = random_postures(robot, 400, 3)
    for side in SIDES:
        gripper = robot.spec.arms[side].gripper
        width = (q[:, robot.finger_index[side][0]] - gripper.finger_offset[0]) / gripper.finger_per_width[0]
        hand = {g for g in range(gm.ngeoms) if gm.geometryObjects[g].parentJoint in robot.hand_joint_ids[side]}
        mask = np.array([bool({p.first, p.second} & hand) and "hit fixture" in label
                         for p, label in zip(gm.collisionPairs, labels)])
        T_world_tool = robot.tool_pose(side, q)
        got = hands.hits(side, T_world_tool, width)
        assert np.array_equal(got, checker.collides_masked(q, mask)), side
        assert 0 < got.sum() < len(got), side          # the sample mixes both outcomes
        first = hands.first_hit(side, T_world_tool, width)
        assert np.array_equal(first >= 0, got)
        for k in np.flatnonzero(got)[:20]:             # the fixture it names is one the robot's hand hits
            named = mask & np.array([label.endswith(f"hit fixture {hands.names[first[k]]}") for label in labels])
            assert checker.collides_masked(q[k:k + 1], named)[0]


def test_home_is_free_and_a_hand_in_the_table_collides(robot):
    arm = robot.arms["right"]
    T_world_tool = arm.fk(robot.q_home[arm.q_index])
    free = CollisionChecker(robot, [table_at(T_world_tool[2, 3] - 0.3)])
    hit = CollisionChecker(robot, [table_at(T_world_tool[2, 3])])
    assert not free.collides(robot.q_home[None])[0]
    assert hit.collides(robot.q_home[None])[0]
    assert not hit.collides(robot.q_home[None], fixtures=False)[0]


def test_held_object_ignores_only_the_holding_fingers(robot):
    side = "right"
    g = robot.spec.arms[side].gripper
    width = 0.5 * (g.min_width + g.max_width)
    # a block slightly wider than the jaw, centred between the pads: the fingers squeeze it
    block = trimesh.creation.box((0.01, width + 0.002, 0.01))
    checker = CollisionChecker(robot, (), (block.vertices, block.faces))
    q = robot.configuration(width={side: width})
    arm = robot.arms[side]
    gm, gd = robot.collision_model, robot.collision_model.createData()
    pin.updateGeometryPlacements(robot.model, robot.data, gm, gd, q[0])
    pads = [gd.oMg[gm.getGeometryId(n)].translation for n in g.pad_geometries]
    T_world_object = arm.fk(q[0, arm.q_index])
    T_world_object[:3, 3] = 0.5 * (pads[0] + pads[1])
    assert checker.collides(q, T_world_object, holding=())[0]        # lying there, the fingers crush it
    assert not checker.collides(q, T_world_object, holding=(side,))[0]  # held: fingers may touch it
    assert checker.collides(q, T_world_object, holding=("left",))[0]   # held by the other hand: still crushed


def test_hands_at_the_same_point_collide(robot):
    from dualarm_cli.robot.ik import solve_ik

    T = np.eye(4)
    T[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]  # tool z forward
    T[:3, 3] = [0.6, 0.0, 0.25] if robot.spec.name == "baxter" else [0.5, 0.0, 0.3]
    q_arm = {}
    for side in SIDES:
        res = solve_ik(robot.arms[side].chain, T[None], seed=1)
        assert res.ok[0], side
        q_arm[side] = res.q
    q = robot.configuration(q_arm)
    checker = CollisionChecker(robot)
    assert checker.hands_collide(q)[0]
    q_apart = robot.configuration({"right": q_arm["right"]})  # the left arm back home
    assert not checker.hands_collide(q_apart)[0]


def test_quaternions_match_scipy_for_every_rotation():
    """The free-flyer quaternions the checker uses equal scipy's (up to sign), half turns included."""
    from scipy.spatial.transform import Rotation

    from dualarm_cli.robot.collision import quaternions_xyzw

    rotations = Rotation.concatenate([Rotation.random(2000, random_state=3),
                                      Rotation.from_rotvec(np.pi * np.eye(3)), Rotation.identity()])
    q, ref = quaternions_xyzw(rotations.as_matrix()), rotations.as_quat()
    assert np.allclose(np.abs(np.sum(q * ref, axis=1)), 1.0, atol=1e-12)

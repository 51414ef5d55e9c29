"""Clearance margins (docs/clearance.md): coal's security margins per pair, the continuous bound inside
SegmentCheck.motion, the scene's [clearance] table. The margins a planned plan keeps, measured densely with coal:
tests/test_motion.py (assert_margins_kept)."""

from __future__ import annotations

import subprocess
import sys

import coal
import numpy as np
import pinocchio as pin
import pytest

from conftest import DEMO_SCENE, ROOT, assert_input_error
from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.io.scene import load_scene
from dualarm_cli.motion.validity import SegmentCheck
from dualarm_cli.params import ClearanceParams
from dualarm_cli.robot.collision import CollisionChecker, Obstacle
from dualarm_cli.robot.model import load_robot

ZERO = {ClearanceParams.field_of(c): 0.0 for c in ClearanceParams().margins()}


@pytest.fixture(scope="module")
def baxter():
    return load_robot(load_robot_spec("baxter"))


def cube(centre: np.ndarray, side: float) -> Obstacle:
    """An axis-aligned cube of ``side`` m around ``centre`` (3,), world frame."""
    h = side / 2
    v = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    T = np.eye(4)
    T[:3, 3] = centre
    return Obstacle("cube", v, faces, T)


def test_a_broad_phase_pool_honours_coal_security_margins_on_two_boxes_5_mm_apart():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "free")
    gm = pin.GeometryModel()
    a = gm.addGeometryObject(pin.GeometryObject("a", joint, pin.SE3.Identity(), coal.Box(0.1, 0.1, 0.1)))
    b = gm.addGeometryObject(pin.GeometryObject("b", 0, 0, pin.SE3(np.eye(3), np.array([0.105, 0.0, 0.0])),
                                                coal.Box(0.1, 0.1, 0.1)))
    gm.addCollisionPair(pin.CollisionPair(a, b))
    pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(model, gm, 1)
    q = np.zeros((3, 1), order="F")
    seen = {}
    for margin in (0.0, 0.003, 0.010):
        pool.getGeometryData(0).collisionRequests[0].security_margin = margin
        seen[margin] = bool(pin.computeCollisionsInParallel(1, pool, q, True)[0])
    assert seen == {0.0: False, 0.003: False, 0.010: True}


def test_a_fixture_5_mm_from_the_hand_collides_at_a_10_mm_margin_and_not_at_3_mm(baxter):
    """A cube placed 5 mm off the right hand's palm at home (its distance measured with coal): robot_fixture 10 mm
    reports it, 3 mm does not, and contact only does not."""
    q = baxter.q_home[None]
    gm = baxter.collision_model
    gd = pin.GeometryData(gm)
    pin.updateGeometryPlacements(baxter.model, baxter.model.createData(), gm, gd, baxter.q_home)
    lowest = gd.oMg[gm.getGeometryId("right_hand_link_0")].translation

    # below the palm's cylinder: the height at which coal's distance to the robot is 5 mm
    def checker_at(z: float, clearance) -> CollisionChecker:
        return CollisionChecker(baxter, [cube(np.array([lowest[0], lowest[1], z]), 0.01)], clearance=clearance)

    def distance(z: float) -> float:
        ch = checker_at(z, None)
        g = pin.GeometryData(ch.geometry_model)
        pin.computeDistances(ch.model, ch.model.createData(), ch.geometry_model, g, baxter.q_home)
        return min(g.distanceResults[int(k)].min_distance for k in ch.fixture_pairs)

    lo, hi = lowest[2] - 0.3, lowest[2]
    for _ in range(40):                        # bisection on the cube's height
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if distance(mid) > 0.005 else (lo, mid)
    z = (lo + hi) / 2
    assert abs(distance(z) - 0.005) < 1e-5
    verdicts = {m: bool(checker_at(z, ClearanceParams(**{**ZERO, "robot_fixture": m, "sample_clearance": 0.0}))
                        .collides(q)[0]) for m in (0.010, 0.003)}
    assert verdicts == {0.010: True, 0.003: False}
    assert not checker_at(z, None).collides(q)[0]


def _grazing_cube(robot, q_a: np.ndarray, q_b: np.ndarray):
    """A 0.2 mm cube at a box corner of the right hand's fingers where the straight line from ``q_a`` to ``q_b`` (nq,)
    passes it 40 % of the way along, placed from FK, that neither end touches (the first such corner)."""
    gm = robot.collision_model
    gd = pin.GeometryData(gm)
    q_mid = q_a + 0.4 * (q_b - q_a)
    pin.updateGeometryPlacements(robot.model, robot.model.createData(), gm, gd, q_mid)
    for g, geom in enumerate(gm.geometryObjects):
        if not geom.name.startswith("r_gripper") or not isinstance(geom.geometry, coal.Box):
            continue
        h = np.asarray(geom.geometry.halfSide) * (1 - 1e-3)
        for corner in np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h:
            p = gd.oMg[g].homogeneous @ np.append(corner, 1.0)
            checker = CollisionChecker(robot, [cube(p[:3], 0.0002)])
            hits = checker.collides(np.stack([q_a, q_mid, q_b]))
            if hits.tolist() == [False, True, False]:
                return p[:3]
    raise AssertionError("no corner of the right fingers grazes a cube between the ends")


def test_a_motion_grazing_a_cube_between_two_samples_that_clear_it_is_rejected(baxter):
    """The right arm turns 0.0049 rad at the shoulder: sampled every 0.005 rad (the former sweep) only its ends are
    checked and both clear the cube; 0.001 rad sampling sees the contact; the continuous check rejects it."""
    q_a = baxter.q_home.copy()
    arm = baxter.arms["right"].q_index
    q_b = q_a.copy()
    q_b[arm[0]] += 0.0049                 # one piece of the former 0.005 rad sweep
    centre = _grazing_cube(baxter, q_a, q_b)
    line = np.stack([q_a[arm], q_b[arm]])
    contact = SegmentCheck(CollisionChecker(baxter, [cube(centre, 0.0002)]), q_a, arm)
    assert contact.motion(line, step=0.005).free                  # the ends clear it
    assert not contact.motion(line, step=0.001).free               # it is there between them
    margins = SegmentCheck(CollisionChecker(baxter, [cube(centre, 0.0002)], clearance=ClearanceParams(**ZERO)),
                           q_a, arm)
    verdict = margins.motion(line, locate=True)
    assert not verdict.free
    assert verdict.pairs and all(p.endswith("/cube") for p in verdict.pairs)


def test_the_continuous_samples_keep_every_point_within_2_eps_of_travel(baxter):
    """Along a long motion the bound's samples lie so that no point of the robot (FK of every box corner of the
    right hand and fingers, measured here) moves more than 2 eps between consecutive samples."""
    checker = CollisionChecker(baxter, clearance=ClearanceParams())
    arm = baxter.arms["right"].q_index
    q_a = baxter.q_home.copy()
    check = SegmentCheck(checker, q_a, arm)
    line = np.stack([q_a[arm], q_a[arm] + np.array([0.4, -0.3, 0.5, 0.6, -0.7, 0.8, 1.0])])
    samples = check.full(check.samples(line))
    gm = baxter.collision_model
    gd = pin.GeometryData(gm)
    corners = []
    for q in samples:
        pin.updateGeometryPlacements(baxter.model, baxter.model.createData(), gm, gd, q)
        pts = []
        for g, geom in enumerate(gm.geometryObjects):
            if geom.name.startswith("r_gripper") and isinstance(geom.geometry, coal.Box):
                h = np.asarray(geom.geometry.halfSide)
                for c in np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h:
                    pts.append((gd.oMg[g].homogeneous @ np.append(c, 1.0))[:3])
        corners.append(pts)
    travel = np.linalg.norm(np.diff(np.array(corners), axis=0), axis=2).max()
    assert travel <= 2 * ClearanceParams().sample_clearance
    assert travel > 0.2 * ClearanceParams().sample_clearance      # and the bound is not absurdly loose here


def _scene_with(tmp_path, table: str):
    text = DEMO_SCENE.read_text().replace("../objects", str(ROOT / "objects")) + "\n[clearance]\n" + table + "\n"
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def test_the_scene_clearance_table_sets_the_margins_and_rejects_bad_keys_and_values(tmp_path):
    scene = load_scene(_scene_with(tmp_path, "robot_fixture = 0.02\nself = 0.001"))
    assert scene.clearance.robot_fixture == 0.02 and scene.clearance.self_links == 0.001
    assert scene.clearance.hand_hand == ClearanceParams().hand_hand
    assert load_scene(DEMO_SCENE).clearance == ClearanceParams()
    for table, named in (("robot_fixtures = 0.01", "robot_fixtures"), ("hand_hand = -0.001", "hand_hand"),
                         ("arm_arm = \"10 mm\"", "arm_arm"), ("object_fixture = 10", "object_fixture")):
        path = _scene_with(tmp_path, table)
        with pytest.raises(Exception) as info:
            load_scene(path)
        assert named in str(info.value)


def test_plan_motion_exits_2_naming_a_bad_clearance_key(tmp_path):
    path = _scene_with(tmp_path, "finger_object = 0.003")
    result = subprocess.run([sys.executable, "-m", "dualarm_cli", "plan-motion", "--scene", str(path),
                             "--start-q", "{}", "--goal-q", '{"right_s0": 0.1}'], capture_output=True, text=True)
    assert_input_error(result, "finger_object")

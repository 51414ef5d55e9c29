"""The smallest distance over a segment's samples (SegmentCheck.smallest, robot/nearest.py): its broad phase bounds
every pair's coal distance from below, and the answer is the same number as pinocchio's computeDistances over every
pair of the class at every sample (the brute force it replaces), for both robots, a carried and a resting object."""

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest

from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.io.scene import load_scene
from dualarm_cli.motion.validity import SegmentCheck, densify
from dualarm_cli.params import ClearanceParams
from dualarm_cli.robot.collision import CollisionChecker, scene_obstacles
from dualarm_cli.robot.model import load_robot
from conftest import DEMO_SCENE, OBJECTS, SCENES

SCENE = {"baxter": DEMO_SCENE, "dual_panda": SCENES / "dual_panda.toml"}


@pytest.fixture(scope="module", params=["baxter", "dual_panda"])
def cell(request):
    robot = load_robot(load_robot_spec(request.param))
    part = load_mesh(OBJECTS / "l_bracket.stl")
    checker = CollisionChecker(robot, scene_obstacles(load_scene(SCENE[request.param])), (part.vertices, part.faces),
                               clearance=ClearanceParams())
    return robot, checker


def right_arm_samples(robot, seed, n=3):
    """A right-arm polyline through ``n`` random configurations, sampled every 0.3 rad (a segment's samples)."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.arms["right"].lower, robot.arms["right"].upper
    return densify(rng.uniform(lo, hi, (n, len(lo))), 0.3)


def afresh(gd: pin.GeometryData) -> pin.GeometryData:
    """``gd`` with coal's GJK starting each pair's distance afresh, not from that pair's last answer (which moves it
    within GJK's tolerance, ~1e-6 m): the distances then do not depend on which pairs were measured before."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        for request in gd.distanceRequests:
            request.enable_cached_gjk_guess = False
    return gd


def brute_force(check: SegmentCheck, q_active: np.ndarray, c: str) -> float:
    """Every pair of class ``c`` of the check's mask at every sample, by computeDistances (the object's support pairs
    skipped near a rest but at the samples next to one outside the zone, as the check does)."""
    checker = check.checker
    mask = check._mask & (checker.pair_classes.classes(check.context) == c)
    gd, data = afresh(pin.GeometryData(checker.geometry_model)), checker.model.createData()
    for k, on in enumerate(mask):
        gd.activateCollisionPair(k) if on else gd.deactivateCollisionPair(k)
    configurations = check.full(q_active)
    poses = [check.object_poses(q[None]) for q in configurations]
    poses = [None if T is None else np.asarray(T).reshape(-1, 4, 4)[:1] for T in poses]
    near = [T is not None and any(np.linalg.norm(T[0, :3, 3] - R[:3, 3]) < check._near_zone for R in check.rests)
            for T in poses]
    best = math.inf
    for k, (q, T) in enumerate(zip(configurations, poses)):
        if c == "object_fixture" and all(near[max(0, k - 1):k + 2]):     # near, and so are its neighbours
            continue
        pin.computeDistances(checker.model, data, checker.geometry_model, gd, checker.full_configuration(q[None], T)[0])
        best = min([best] + [gd.distanceResults[int(k)].min_distance for k in np.flatnonzero(mask)])
    return best


def checks(robot, checker, q_first):
    """A carry in the right hand (the bracket 6 cm out of the tool) from a rest at the arm's ``q_first``, and the bracket
    resting there (near its rest: there its support pairs are the contact model's)."""
    T_tool_object = np.eye(4)
    T_tool_object[2, 3] = 0.06
    arm = robot.arms["right"].q_index
    q = robot.q_home.copy()
    q[arm] = q_first
    T_world_object = robot.tool_pose("right", q[None])[0] @ T_tool_object
    carry = SegmentCheck(checker, robot.q_home.copy(), arm, {"right": T_tool_object}, None, ("right",),
                         rests=(T_world_object,), rest_clearance=0.5)      # a wide near zone: some samples in it
    resting = SegmentCheck(checker, robot.q_home.copy(), arm, T_world_object=T_world_object, taking=("right",),
                           rests=(T_world_object,))
    return carry, resting


@pytest.mark.parametrize("seed", [1, 2])
def test_the_smallest_distance_of_each_class_is_the_brute_forces(cell, seed):
    robot, checker = cell
    q_active = right_arm_samples(robot, seed)
    for check in checks(robot, checker, q_active[0]):
        of_class = checker.pair_classes.classes(check.context)
        classes = sorted({str(c) for c in of_class[check._mask]})
        got = check.smallest(q_active, classes)
        for c in classes:
            want = brute_force(check, q_active, c)
            assert got[c] == want or abs(got[c] - want) <= 1e-12, (c, got[c], want)
        assert any(math.isfinite(v) for v in got.values())
    carry = checks(robot, checker, q_active[0])[0]
    T = carry.object_poses(carry.full(q_active))
    near = np.linalg.norm(T[:, :3, 3] - carry.rests[0][:3, 3], axis=1) < carry._near_zone
    # the carry's samples start in the near zone (some with both neighbours in it: left out) and leave it
    assert not near.all() and any(near[max(0, k - 1):k + 2].all() for k in range(len(near)))


def test_the_broad_phase_bounds_every_pair_from_below(cell):
    """Each pair's bound at each sample is at most its coal distance (computeDistances, every pair of the model)."""
    robot, checker = cell
    q_active = right_arm_samples(robot, seed=3, n=2)[::4]
    carry = checks(robot, checker, q_active[0])[0]
    q = carry.full(q_active)
    q_full = checker.full_configuration(q, carry.object_poses(q))
    nearest, gm = checker.nearest, checker.geometry_model
    pairs = np.arange(len(gm.collisionPairs))
    lower = nearest._lower_bounds(q_full, pairs)
    gd, data = pin.GeometryData(gm), checker.model.createData()
    for n, qf in enumerate(q_full):
        pin.computeDistances(checker.model, data, gm, gd, qf)
        exact = np.array([gd.distanceResults[int(k)].min_distance for k in pairs])
        assert np.all(lower[n] <= exact + 1e-9), np.max(lower[n] - exact)
    assert (lower > 0.05).mean() > 0.5            # and bounds most pairs away: the broad phase has work it saves

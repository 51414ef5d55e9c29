"""The robot loader: models build from the shipped descriptions, per-arm FK matches the full model,
and the jaw-width mapping puts the finger pads exactly ``width`` apart."""

import coal
import numpy as np
import pinocchio as pin
import pytest

from dualarm_cli.io.robotfile import SIDES, load_robot_spec
from dualarm_cli.robot.model import load_robot

ROBOTS = ["baxter", "dual_panda"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(load_robot_spec(request.param))


def test_loads_with_srdf_pairs_removed(robot):
    n = robot.collision_model.ngeoms
    assert 0 < len(robot.collision_model.collisionPairs) < n * (n - 1) // 2
    for side in SIDES:
        arm = robot.arms[side]
        assert arm.model.nq == 7 and arm.chain.n == 7
        assert np.all(arm.lower < arm.upper)
    assert robot.configuration().shape == (1, robot.model.nq)
    assert len(robot.joint_names()) == robot.model.nq


def test_home_posture_is_free_of_self_collision(robot):
    gd = robot.collision_model.createData()
    assert not pin.computeCollisions(robot.model, robot.data, robot.collision_model, gd, robot.q_home, False)


def test_arm_fk_equals_full_model_fk(robot):
    rng = np.random.default_rng(0)
    for side in SIDES:
        arm = robot.arms[side]
        q_arm = rng.uniform(arm.lower, arm.upper, (20, 7))
        q_full = robot.configuration({side: q_arm})
        frame = robot.model.getFrameId(arm.spec.tool_frame)
        for qa, qf in zip(q_arm, q_full):
            pin.framesForwardKinematics(robot.model, robot.data, qf)
            np.testing.assert_allclose(arm.fk(qa), robot.data.oMf[frame].homogeneous, atol=1e-12)


def test_jaw_width_is_the_distance_between_the_pads(robot):
    gm = robot.collision_model
    gd = gm.createData()
    for side in SIDES:
        g = robot.spec.arms[side].gripper
        a, b = (gm.getGeometryId(name) for name in g.pad_geometries)
        for width in np.linspace(g.min_width, g.max_width, 7):
            q = robot.configuration(width={side: width})[0]
            pin.updateGeometryPlacements(robot.model, robot.data, gm, gd, q)
            distance = coal.distance(gm.geometryObjects[a].geometry, coal.Transform3s(gd.oMg[a]),
                                     gm.geometryObjects[b].geometry, coal.Transform3s(gd.oMg[b]),
                                     coal.DistanceRequest(), coal.DistanceResult())
            assert abs(distance - width) < 2e-4, (side, width, distance)

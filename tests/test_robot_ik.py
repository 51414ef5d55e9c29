"""Batched FK and IK on both shipped robots: FK agrees with pinocchio, IK solutions reach their
targets within tolerance and joint limits, far targets are rejected, results are reproducible
and independent of the batch and of the number of worker processes."""

import numpy as np
import pinocchio as pin
import pytest

from dualarm_cli.io.robotfile import SIDES, load_robot_spec
from dualarm_cli.params import IKParams
from dualarm_cli.robot.ik import out_of_reach, solve_ik
from dualarm_cli.robot.kinematics import fk, fk_jacobian
from dualarm_cli.robot.model import load_robot
from dualarm_cli.robot.parallel import ParallelIK

ROBOTS = ["baxter", "dual_panda"]
PLANNING = IKParams()
BENCHMARK = IKParams(tol_position=1e-5, tol_rotation=1e-5, restarts=100)


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(load_robot_spec(request.param))


def random_targets(arm, n, seed):
    q = np.random.default_rng(seed).uniform(arm.lower, arm.upper, (n, 7))
    return q, fk(arm.chain, q)


def test_batched_fk_and_jacobian_equal_pinocchio(robot):
    for side in SIDES:
        arm = robot.arms[side]
        q, T = random_targets(arm, 100, 1)
        _, _, J = fk_jacobian(arm.chain, q)
        for k in range(len(q)):
            np.testing.assert_allclose(T[k], arm.fk(q[k]), rtol=0, atol=1e-12)
            J_pin = pin.computeFrameJacobian(arm.model, arm.data, q[k], arm.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(J[k], J_pin, rtol=0, atol=1e-12)


@pytest.mark.parametrize("params", [PLANNING, BENCHMARK], ids=["planning", "benchmark"])
def test_ik_solutions_reach_their_targets_within_limits(robot, params):
    for side in SIDES:
        arm = robot.arms[side]
        _, T = random_targets(arm, 300, 2)
        res = solve_ik(arm.chain, T, params, seed=0)
        assert res.ok.mean() >= 0.98
        assert not res.out_of_reach.any()
        q = res.q[res.ok]
        assert np.all(q >= arm.lower) and np.all(q <= arm.upper)
        for qk, Tk in zip(q, T[res.ok]):
            T_reached = arm.fk(qk)  # pinocchio, independent of the solver's own kinematics
            assert np.linalg.norm(T_reached[:3, 3] - Tk[:3, 3]) <= params.tol_position
            assert np.linalg.norm(pin.log3(Tk[:3, :3] @ T_reached[:3, :3].T)) <= params.tol_rotation * (1 + 1e-9)


def test_far_targets_are_rejected_and_the_reach_bound_holds(robot):
    arm = robot.arms["right"]
    _, T = random_targets(arm, 2000, 3)
    assert not out_of_reach(arm.chain, T).any()  # the bound never rejects a reachable pose
    far = T[:50].copy()
    tool_offset = np.linalg.norm(arm.chain.p_tool)
    far[:, :3, 3] = arm.chain.shoulder + 1.01 * (arm.chain.reach + tool_offset) * np.array([0.0, 0.0, 1.0])
    res = solve_ik(arm.chain, far, PLANNING)
    assert res.out_of_reach.all() and not res.ok.any()


def test_results_are_reproducible_and_independent_of_the_batch(robot):
    arm = robot.arms["left"]
    _, T = random_targets(arm, 64, 4)
    a = solve_ik(arm.chain, T, PLANNING, seed=7)
    b = solve_ik(arm.chain, T, PLANNING, seed=7)
    part = solve_ik(arm.chain, T[10:20], PLANNING, seed=7, index0=10)
    assert a.q.tobytes() == b.q.tobytes()
    assert a.q[10:20].tobytes() == part.q.tobytes()
    assert (a.seeds > 1).any()  # some targets needed random restarts, so the seeds were exercised
    other = solve_ik(arm.chain, T, PLANNING, seed=8)
    assert not np.array_equal(other.q[a.seeds > 1], a.q[a.seeds > 1])


def test_one_and_two_workers_return_the_same_bytes(robot):
    params = IKParams(chunk=50)
    _, T = random_targets(robot.arms["right"], 230, 5)
    results = []
    for workers in (1, 2):
        with ParallelIK(robot.spec, workers) as solver:
            results.append(solver.solve("right", T, params, seed=11))
            again = solver.solve("right", T, params, seed=11)  # the pool is reused
    assert again.q.tobytes() == results[1].q.tobytes()
    one, two = results
    for field in ("ok", "q", "position_error", "rotation_error", "out_of_reach", "seeds"):
        assert getattr(one, field).tobytes() == getattr(two, field).tobytes(), field
    assert one.ok.mean() >= 0.98
    whole = solve_ik(robot.arms["right"].chain, T, params, seed=11)  # no chunking at all
    assert whole.q.tobytes() == one.q.tobytes()


def test_a_seed_a_half_turn_off_the_target_is_not_taken_for_a_solution(robot):
    """At a rotation error of exactly pi the error's antisymmetric part vanishes: the solver must
    still see a half turn, not zero, and never report the seed itself as a solution."""
    for side in SIDES:
        arm = robot.arms[side]
        q0, T0 = random_targets(arm, 20, 3)
        half_turn = np.diag([-1.0, -1.0, 1.0])                 # pi about the tool's z axis
        T = T0.copy()
        T[:, :3, :3] = T0[:, :3, :3] @ half_turn
        res = solve_ik(arm.chain, T, PLANNING, seed=0, q_first=q0)
        for k in np.flatnonzero(res.ok):
            T_reached = arm.fk(res.q[k])
            assert np.linalg.norm(pin.log3(T[k, :3, :3] @ T_reached[:3, :3].T)) <= PLANNING.tol_rotation * (1 + 1e-9)
            assert not np.allclose(res.q[k], q0[k])

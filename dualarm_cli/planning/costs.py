"""Estimated durations (s) of the motions between key postures, from joint distances and velocity limits.

The weights of the manipulation graph until the motion layer has planned an edge
(docs/graph.md, "Costs"). Between two configurations an arm needs at least
``max_k |q_b[k] - q_a[k]| / v[k]`` seconds (``v``: the URDF's velocity limits,
``robot.model.velocityLimit``). A straight tool line of length ``d`` (approach, retreat,
lift, lower) takes ``d * max_k |dq[k]| / v[k]``, ``dq = J^+ u`` the joint velocity that
moves the tool at unit speed along ``u`` without turning it (the arm's geometric Jacobian at
the posture). A grasp change is what the hands do at it (CONTRACT.md's segment kinds):

- *take*: transit from home to the grasp, approach ``approach_distance``, close the fingers
  (``finger_time``);
- *release*: open (``finger_time``), retreat ``approach_distance``, transit home;
- *carry*: lift ``lift_distance`` if the object rested, move every carrying arm (they move
  together: the slowest sets the time), lower ``lift_distance`` if it comes to rest.

Arrays: joint values ``(N, 7)`` rad, times ``(N,)`` s.
"""

from __future__ import annotations

import numpy as np

from ..params import GraphParams, MotionParams
from ..robot.kinematics import fk_jacobian
from ..robot.model import Robot


class DurationModel:
    """Motion time estimates of one robot (velocity limits, home posture, tool axes).

    The approach and lift distances are the motion layer's (``MotionParams``), so that the
    estimates time the segments the motion layer plans."""

    def __init__(self, robot: Robot, params: GraphParams = GraphParams(), motion: MotionParams = MotionParams()):
        self.robot = robot
        self.params = params
        self.motion = motion
        self.v = {side: np.asarray(robot.model.velocityLimit, dtype=float)[arm.q_index]
                  for side, arm in robot.arms.items()}
        self.q_home = {side: robot.q_home[arm.q_index] for side, arm in robot.arms.items()}
        self.approach_axis = {side: np.asarray(robot.spec.arms[side].gripper.approach_axis, dtype=float)
                              for side in robot.arms}

    def travel(self, side: str, q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
        """Least time (s) of the ``side`` arm from ``q_a`` to ``q_b`` (broadcast ``(N, 7)``) at its velocity limits."""
        return np.max(np.abs(np.asarray(q_b) - np.asarray(q_a)) / self.v[side], axis=-1)

    def from_home(self, side: str, q: np.ndarray) -> np.ndarray:
        """Least time (s) between home and ``q`` ``(N, 7)``."""
        return self.travel(side, self.q_home[side], q)

    def lines(self, side: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Times (s) of the approach (``approach_distance`` along the tool's approach axis) and of the lift
        (``lift_distance`` along world z) at postures ``q`` ``(N, 7)``: ``(N,)`` each."""
        q = np.atleast_2d(q)
        if not len(q):
            return np.zeros(0), np.zeros(0)
        R, _, J = fk_jacobian(self.robot.arms[side].chain, q)
        u_approach = R @ self.approach_axis[side]                          # (N, 3) world
        twists = np.zeros((len(q), 6, 2))                                  # move along u without turning
        twists[:, :3, 0] = u_approach
        twists[:, 2, 1] = 1.0
        # least-norm joint velocities J^T (J J^T)^-1 twist (damped near singular postures)
        JJt = J @ J.transpose(0, 2, 1) + self.params.jacobian_damping * np.eye(6)
        dq = J.transpose(0, 2, 1) @ np.linalg.solve(JJt, twists)          # (N, 7, 2)
        per_metre = np.max(np.abs(dq) / self.v[side][None, :, None], axis=1)   # (N, 2) s/m
        return self.motion.approach_distance * per_metre[:, 0], self.motion.lift_distance * per_metre[:, 1]

    def take(self, side: str, q: np.ndarray, approach: np.ndarray) -> np.ndarray:
        """A hand takes the object: transit from home to ``q``, approach (times ``approach``), close."""
        return self.from_home(side, q) + approach + self.params.finger_time

    def release(self, side: str, q: np.ndarray, approach: np.ndarray) -> np.ndarray:
        """A hand lets go: open, retreat (times ``approach``), transit home."""
        return self.params.finger_time + approach + self.from_home(side, q)

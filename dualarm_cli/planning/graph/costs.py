"""Lower bounds (s) of the motions between key postures, from joint distances, velocity and acceleration limits.

The weights of the manipulation graph until the motion layer has planned an edge, and the
lower bounds its A* search relies on (docs/graph.md, "Costs"). Every bound here is *provable*
for the motion layer's trajectories (docs/motion.md): each segment is timed by TOPP-RA from
rest to rest under ``limit_scale`` (<= 1) of the velocity limits ``v`` (the URDF's) and
acceleration limits ``a`` (the robot description's ``[acceleration_limits]``), and the
segments of an edge follow one another in time.

- A joint that moves ``d`` from rest to rest needs at least ``T(d) = d/v + v/a`` if
  ``d > v^2/a`` (it reaches ``v``), else ``2 sqrt(d/a)`` (the bang-bang profile). ``T`` is
  concave with ``T(0) = 0``, hence subadditive: a chain of rest-to-rest segments whose joint
  travels add up to at least the net displacement takes at least ``T`` of the net
  displacement, whatever the segments (transit, approach, lift, OMPL's detours). So an arm
  going from ``q_a`` to ``q_b`` through any segments needs ``max_k T_k(|q_b[k] - q_a[k]|)``.
- Fingers: a grasp closes the jaw from the pre-grasp opening to the grasp's width; the motion
  layer opens it by ``MotionParams.finger_margin`` (``narrow_finger_margin`` where the wide
  opening collides), at most to the jaw's ``max_width``, and opens it by ``finger_margin`` to
  let go. Each finger joint moves half the width change: ``fingers`` is ``T`` of that for the
  least of the two openings (the model must be built with the motion layer's parameters).
- Arms move one at a time except in a two-handed carry, where both move in one segment (the
  slower sets the time); an idle arm that steps aside returns home within the same segment,
  so it adds nothing to the other arm's bound.

So, following the motion layer's order (releasing, then carrying, then taking):

- *take*: home to the grasp (transit and approach), then close the fingers;
- *release*: open the fingers, then back home (retreat and transit);
- *regrasp* by the same hand: open, from the old grasp to the new, close (no transit home);
- *carry*: from one posture to the other with the grasp kept (lift, transfer, set down).

Arrays: joint values ``(N, 7)`` rad, grasp indices ``(N,)``, times ``(N,)`` s.
"""

from __future__ import annotations

import numpy as np

from ...io.robotfile import SIDES
from ...params import MotionParams
from ...robot.model import Robot


class RestToRest:
    """The least time (s) to move ``|d|`` from rest to rest with speed at most ``v`` and acceleration at most ``a``
    (per joint; ``a`` inf: ``|d| / v``), its constants computed once: the search's hot loop calls it."""

    def __init__(self, v: np.ndarray, a: np.ndarray):
        v, a = np.asarray(v, dtype=float), np.asarray(a, dtype=float)
        finite = np.isfinite(a)
        with np.errstate(divide="ignore", invalid="ignore"):
            self.cruise_from = np.where(finite, v * v / a, 0.0)      # the travel beyond which the joint reaches v
            self.inv_v = 1.0 / v
            self.v_a = np.where(finite, v / a, 0.0)
            self.four_a = np.where(finite, 4.0 / a, 0.0)

    def __call__(self, d: np.ndarray) -> np.ndarray:
        d = np.abs(np.asarray(d, dtype=float))
        return np.where(d > self.cruise_from, d * self.inv_v + self.v_a, np.sqrt(d * self.four_a))


def rest_to_rest(d: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """:class:`RestToRest` of ``v`` and ``a`` at ``d`` (broadcast)."""
    return RestToRest(v, a)(d)


class DurationModel:
    """Lower bounds of motion times of one robot (velocity and acceleration limits, home posture, grasp widths).

    ``grasps``: side -> grasp set (``width`` (G,) m), for the finger times."""

    def __init__(self, robot: Robot, grasps, motion: MotionParams = MotionParams()):
        self.robot = robot
        self.motion = motion
        v, a = robot.velocity_limit, robot.acceleration_limit
        self.v = {side: v[arm.q_index] for side, arm in robot.arms.items()}
        self.a = {side: a[arm.q_index] for side, arm in robot.arms.items()}
        self._times = {side: RestToRest(self.v[side], self.a[side]) for side in robot.arms}
        self.q_home = {side: robot.q_home[arm.q_index] for side, arm in robot.arms.items()}
        self._fingers = {}
        for side in robot.arms:
            gripper = robot.spec.arms[side].gripper
            width = np.asarray(grasps[side].width, dtype=float)
            opened = gripper.opened(width, min(motion.finger_margin, motion.narrow_finger_margin))
            fi = robot.finger_index[side]
            travel = robot.finger_values(side, opened) - robot.finger_values(side, width)     # (G, n_fingers)
            self._fingers[side] = np.max(rest_to_rest(travel, v[fi], a[fi]), axis=-1) if len(width) else np.zeros(0)

    def travel(self, side: str, q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
        """Least time (s) of the ``side`` arm from rest at ``q_a`` to rest at ``q_b`` (broadcast ``(N, 7)``)."""
        return np.max(self._times[side](np.asarray(q_b) - np.asarray(q_a)), axis=-1)

    def from_home(self, side: str, q: np.ndarray) -> np.ndarray:
        """Least time (s) between home and ``q`` ``(N, 7)``."""
        return self.travel(side, self.q_home[side], q)

    def fingers(self, side: str, grasp) -> np.ndarray:
        """Least time (s) to close (or open) the ``side`` jaw on grasps ``grasp`` (indices)."""
        return self._fingers[side][grasp]

    def least_fingers(self) -> float:
        """The least finger time (s) of any grasp of either hand."""
        return float(min((f.min() for f in self._fingers.values() if len(f)), default=0.0))

    def take(self, side: str, q: np.ndarray, grasp) -> np.ndarray:
        """A hand takes the object: from home to ``q`` (transit, approach), close."""
        return self.from_home(side, q) + self.fingers(side, grasp)

    def release(self, side: str, q: np.ndarray, grasp) -> np.ndarray:
        """A hand lets go: open, back home (retreat, transit)."""
        return self.fingers(side, grasp) + self.from_home(side, q)

    def regrasp(self, side: str, q_a: np.ndarray, grasp_a, q_b: np.ndarray, grasp_b) -> np.ndarray:
        """The same hand lets go of grasp ``grasp_a`` at ``q_a`` and takes grasp ``grasp_b`` at ``q_b`` (no transit home)."""
        return self.fingers(side, grasp_a) + self.travel(side, q_a, q_b) + self.fingers(side, grasp_b)

    def edge(self, before, after) -> float:
        """A lower bound (s) of the motion layer's edge ``before -> after`` (two ``KeyPosture``), from the two postures
        alone as docs/motion.md's table reads them: each releasing, carrying and taking arm's least time, the
        carrying arms together (the slower), the others one after another."""
        total, carry = 0.0, 0.0
        for side in SIDES:
            a, b = before.arms.get(side), after.arms.get(side)
            if a is not None and b is not None and a.grasp == b.grasp:
                carry = max(carry, float(self.travel(side, a.q, b.q)))
            elif a is not None and b is not None:
                total += float(self.regrasp(side, a.q, a.grasp, b.q, b.grasp))
            elif a is not None:
                total += float(self.release(side, a.q, a.grasp))
            elif b is not None:
                total += float(self.take(side, b.q, b.grasp))
        return total + carry

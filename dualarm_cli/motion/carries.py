"""The carries of an edge: the arms that keep their grasps move the object (docs/motion.md).

One arm: lift off a resting support (along its normal), transfer (an OMPL path with the object
in the hand), set down on a resting support (the lift's line solved backwards from the place
posture). Both arms: a closed chain, both arms solved along the object's path (the straight
line between the lifted poses, else :func:`~.object_path.object_path`). Each appends its
segments to a :class:`~.segments.Cursor`. Joint values in radians, poses (4, 4) in metres.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from ..io.robotfile import SIDES
from .cartesian import LineFailure, interpolate_poses, solve_along
from .object_path import object_path
from .records import Grip, MotionFailure
from .segments import Cursor, SegmentPlanner
from .validity import densify


def carry(seg: SegmentPlanner, cur: Cursor, carriers: list[str], before, after, q_after: np.ndarray,
          where: str) -> None:
    """Lift (if resting), transfer, set down (if resting) with the arms ``carriers`` keeping their grasps, from key
    posture ``before`` to ``after`` (full configuration ``q_after`` (nq,))."""
    if len(carriers) == 2:
        carry_closed_chain(seg, cur, before, after, q_after, where)
        return
    side = carriers[0]
    arm = seg.arm_index[side]
    if before.resting:
        lift = seg.params.lift_distance * seg.lift_direction(before.T_world_object, cur.contact)
        seg.line(cur, side, lift, "lift", where, carriers=(side,), rests=(before.T_world_object,))
    top = q_after.copy()
    if after.resting:
        lower = seg.params.lift_distance * seg.lift_direction(after.T_world_object, cur.contact)
        top_arm = seg.line(cur, side, lower, "place", where, reverse_from=q_after)
        top[arm] = top_arm[-1]
    seg.transit(cur, arm, top[arm], "transfer", (side,), where, carriers=(side,))
    if after.resting:
        rows = np.tile(cur.q, (len(top_arm), 1))
        rows[:, arm] = top_arm[::-1]
        check = seg.sweep_or_fail(cur, arm, rows, "place", side, where, carriers=(side,), rests=(after.T_world_object,))
        seg.emit(cur, "place", (side,), rows, grid_step=seg.params.sweep_step * 4, check=check)


def carry_closed_chain(seg: SegmentPlanner, cur: Cursor, before, after, q_after: np.ndarray, where: str) -> None:
    """Both arms carry: the object's path (lift, transfer, set-down), both arms solved along it.

    The object's poses along the path are solved for each arm (seeded by the previous
    solution), so both tools keep their grasps at every row; between rows the hands
    drift apart by at most ``closed_chain_drift`` (checked densely, else the stage fails).
    The lift is solved from the arms' joints now, the set-down backwards from the place
    posture (as a one-arm set-down is), and the transfer from the top of the lift must
    arrive at the top of the set-down on its IK branch (the arms are redundant: solved
    forwards they may reach the place another way); it is the straight line between the
    lifted poses when that is valid, else a path OMPL plans for the object
    (:func:`~.object_path.object_path`).
    """
    step = seg.params.cartesian_step
    T_a, T_b = before.T_world_object, after.T_world_object
    T_a_up, T_b_up = T_a.copy(), T_b.copy()
    if before.resting:
        T_a_up[:3, 3] += seg.params.lift_distance * seg.lift_direction(T_a, cur.contact)
    if after.resting:
        T_b_up[:3, 3] += seg.params.lift_distance * seg.lift_direction(T_b, cur.contact)
    place, q_top = None, q_after
    if after.resting:
        place = chain_rows(seg, cur, interpolate_poses(T_b, T_b_up, step), q_after,
                           f"two-handed place, {where}")[::-1]
        q_top = place[0]
    if before.resting:
        lift = chain_rows(seg, cur, interpolate_poses(T_a, T_a_up, step), cur.q, f"two-handed lift, {where}")
        carry_leg(seg, cur, "lift", lift, (T_a,), where)
    stage = f"two-handed transfer, {where}"
    try:
        rows = chain_rows(seg, cur, interpolate_poses(T_a_up, T_b_up, step), cur.q, stage, q_to=q_top)
        carry_leg(seg, cur, "transfer", rows, (), where, arrive=q_top)
    except MotionFailure as exc:
        rows = object_path(seg, cur, T_a_up, T_b_up, q_top, stage, exc.reason)
        carry_leg(seg, cur, "transfer", rows, (), where, arrive=q_top)
    if place is not None:
        carry_leg(seg, cur, "place", place, (T_b,), where)


def chain_rows(seg: SegmentPlanner, cur: Cursor, T_object: np.ndarray, q_from: np.ndarray, stage: str,
               q_to: np.ndarray | None = None) -> np.ndarray:
    """Full configurations ``(K, nq)`` holding the object at the poses ``T_object`` (K, 4, 4) in both hands' grasps, each
    arm solved from ``q_from`` (nq, row 0) pose by pose, drifting towards ``q_to`` (nq) at the last pose when given
    (:func:`~.cartesian.solve_along`); :class:`MotionFailure` naming ``stage`` where an arm cannot."""
    rows = np.tile(q_from, (len(T_object), 1))
    for s in SIDES:
        idx = seg.arm_index[s]
        try:
            rows[:, idx] = solve_along(seg.robot, s, T_object @ cur.holders[s].T_object_tool, q_from[idx],
                                       seg.params.max_joint_jump, None if q_to is None else q_to[idx])
        except LineFailure as exc:
            raise MotionFailure(stage, exc.why) from None
    return rows


def carry_leg(seg: SegmentPlanner, cur: Cursor, kind: str, rows: np.ndarray, rests, where: str,
              arrive: np.ndarray | None = None) -> None:
    """The two-handed rows ``rows`` (K, nq) from the arms' joints now, checked (the hands' drift, the dense sweep) and
    emitted as one segment; ``arrive`` (nq,): the posture they must end at, within ``max_joint_jump``."""
    both = np.concatenate([seg.arm_index[s] for s in SIDES])
    stage = f"two-handed {kind}, {where}"
    if arrive is not None:
        gap = np.abs(rows[-1] - arrive).max()
        if gap > seg.params.max_joint_jump:
            raise MotionFailure(stage, f"the arms arrive {gap:.2f} rad from the posture they go on from (another "
                                       "IK branch)")
        rows = np.vstack([rows[:-1], arrive[None]])
    drift = hands_drift(seg, rows, cur.holders)
    if drift > seg.params.closed_chain_drift:
        raise MotionFailure(stage, f"the hands disagree on the object by {drift * 1000:.2f} mm")
    check = seg.sweep_or_fail(cur, both, rows, kind, "right and left", where, carriers=SIDES, rests=rests,
                              near=kind != "transfer")
    seg.emit(cur, kind, SIDES, rows, grid_step=seg.params.sweep_step * 4, check=check)


def hands_drift(seg: SegmentPlanner, q_rows: np.ndarray, holders: Mapping[str, Grip]) -> float:
    """Largest disagreement (m) of the two hands on the object along the rows (K, nq), sampled densely.

    The translation of the object's origin, plus its rotation's angle times 0.1 m (a point
    10 cm from the origin).
    """
    dense = densify(q_rows, seg.params.sweep_step)
    T = [seg.robot.tool_pose(s, dense) @ np.linalg.inv(holders[s].T_object_tool) for s in SIDES]
    dp = np.linalg.norm(T[0][:, :3, 3] - T[1][:, :3, 3], axis=1)
    R = np.einsum("nji,njk->nik", T[0][:, :3, :3], T[1][:, :3, :3])
    angle = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1))
    return float(np.max(dp + 0.1 * angle))

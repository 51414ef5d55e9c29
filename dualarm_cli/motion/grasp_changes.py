"""The grasp-state changes of an edge: an arm lets go (release, retreat, home) or takes the object (transit to
the pre-grasp, approach, close) (docs/motion.md, "Segments of an edge").

Each appends its segments to a :class:`~.segments.Cursor` through a
:class:`~.segments.SegmentPlanner`. Joint values in radians (metres for fingers), distances
in metres.
"""

from __future__ import annotations

import numpy as np

from .cartesian import LineFailure, tool_line
from .records import Grip, MotionFailure
from .segments import Cursor, SegmentPlanner


def approach_directions(approach: np.ndarray, closing: np.ndarray) -> list[np.ndarray]:
    """Unit directions in the tool frame the hand may come in along: the approach axis, then the 25 other
    combinations of -1, 0, 1 along (approach, third axis, closing), those most along the approach axis first."""
    third = np.cross(approach, closing)
    out = []
    for a in (1, 0, -1):
        for b in (0, 1, -1):
            for c in (0, 1, -1):
                if a or b or c:
                    d = a * approach + b * third + c * closing
                    out.append(d / np.linalg.norm(d))
    return out


def release(seg: SegmentPlanner, cur: Cursor, side: str, home: bool, where: str) -> None:
    """The ``side`` hand lets go: its fingers open by ``finger_margin``, it retreats, and (if ``home``) goes home."""
    grip = cur.holders.pop(side)
    open_width = seg.robot.spec.arms[side].gripper.opened(grip.width, seg.params.finger_margin)
    seg.fingers_move(cur, side, open_width, "release", where)
    retreat(seg, cur, side, where)
    if home:
        idx = seg.hand_index[side]
        seg.transit(cur, idx, seg.robot.q_home[idx], "transit", (side,), where)


def retreat(seg: SegmentPlanner, cur: Cursor, side: str, where: str) -> None:
    """Back off the released object: along the approach axis, else the other approach directions, shorter."""
    gripper = seg.robot.spec.arms[side].gripper
    R_world_tool = seg.robot.tool_pose(side, cur.q[None])[0][:3, :3]
    d0 = seg.params.approach_distance
    why = ""
    for distance in (d0, d0 / 2, d0 / 4, d0 / 6):
        seg.on_time(f"retreat of the {side} arm, {where}")
        for direction in approach_directions(gripper.approach_axis, gripper.closing_axis):
            try:
                seg.line(cur, side, -distance * (R_world_tool @ direction), "retreat", where, taking=(side,))
                return
            except MotionFailure as exc:
                why = exc.detail
    raise MotionFailure(f"retreat of the {side} arm, {where}", why)


def take(seg: SegmentPlanner, cur: Cursor, side: str, grip: Grip, q_arm: np.ndarray, where: str) -> None:
    """Transit to the pre-grasp, approach along the approach axis, close the fingers on the object at ``grip`` with
    the ``side`` arm's joints ``q_arm`` (7,)."""
    arm = seg.arm_index[side]
    line, q_open, check = approach_line(seg, cur, side, q_arm, grip, where)
    idx = seg.hand_index[side]
    target = q_open.copy()
    target[arm] = line[0]
    seg.transit(cur, idx, target[idx], "transit", (side,), where)
    rows = np.tile(cur.q, (len(line), 1))
    rows[:, arm] = line
    seg.emit(cur, "approach", (side,), rows, grid_step=seg.params.sweep_step * 4, check=check)
    # at a handover the other hand holds the object while this one closes on it: the contract's `handover`
    seg.fingers_move(cur, side, grip.width, "handover" if cur.holders else "grasp", where)
    cur.holders[side] = grip


def approach_line(seg: SegmentPlanner, cur: Cursor, side: str, q_arm: np.ndarray, grip: Grip,
                  where: str) -> tuple[np.ndarray, np.ndarray, object]:
    """The approach's arm rows (K, 7) (pre-grasp first), the grasp configuration (nq,) with open fingers and the
    :class:`~.validity.SegmentCheck` it keeps (its tighter margins, if any).

    The hand approaches along its approach axis by ``approach_distance`` with the fingers
    ``finger_margin`` wider than the jaw width. Where that pre-grasp or line collides (a
    hand close by at a handover, a tray wall, a leg of the part in the way), the narrower
    opening ``narrow_finger_margin``, then 25 other directions (the tool frame's axes, their
    diagonals, off the part's side first: see :func:`approach_directions`), then half the
    distance, a quarter, a sixth, in that order; then the approach axis at each distance again, allowing
    the approach tighter margins than its classes' where it cannot keep them (recorded on the segment).
    """
    arm, fingers = seg.arm_index[side], seg.robot.finger_index[side]
    gripper = seg.robot.spec.arms[side].gripper
    d0, m0, narrow = seg.params.approach_distance, seg.params.finger_margin, seg.params.narrow_finger_margin
    q_grasp = cur.q.copy()
    q_grasp[arm] = q_arm
    R_world_tool = seg.robot.tool_pose(side, q_grasp[None])[0][:3, :3]
    directions = [R_world_tool @ d for d in approach_directions(gripper.approach_axis, gripper.closing_axis)]
    why = ""
    for tighten in (False, True):
        for distance in (d0, d0 / 2, d0 / 4, d0 / 6):
            seg.on_time(f"approach of the {side} arm, {where}")
            for k, direction in enumerate(directions[:1] if tighten else directions):
                found_any = []
                for margin in ((m0, narrow) if k == 0 else (narrow,)):
                    q_open = q_grasp.copy()
                    q_open[fingers] = seg.fingers(side, gripper.opened(grip.width, margin))
                    found = _approach_from(seg, cur, side, q_open, distance, direction, tighten)
                    if not isinstance(found, tuple):
                        why = found
                        continue
                    if not tighten:
                        return found[0], q_open, found[1]
                    found_any.append((_shortfall(found[1].margins), found[0], q_open, found[1]))
                if found_any:        # tighter margins: the opening that keeps the most
                    best = min(found_any, key=lambda f: f[0])
                    return best[1], best[2], best[3]
    raise MotionFailure(f"approach of the {side} arm, {where}", why() if callable(why) else why)


def _shortfall(margins) -> tuple[int, float]:
    """How much a segment's tighter ``margins`` (class -> m; below 0: contact at the samples only) give up: the
    classes checked at the samples only, then the margins kept (more is better)."""
    return sum(m < 0 for m in margins.values()), -sum(max(0.0, m) for m in margins.values())


def _approach_from(seg: SegmentPlanner, cur: Cursor, side: str, q_open: np.ndarray, distance: float,
                   direction: np.ndarray, tighten: bool):
    """The approach's arm rows (K, 7) into ``q_open`` (nq,) from the pre-grasp ``distance`` m back along the unit
    ``direction`` (3,, world) and its check as a tuple, or why not (a string, or a function giving it; the
    pre-grasp alone is solved and checked first: it is cheap); ``tighten``: tighter margins than the classes'
    where the approach cannot keep them."""
    arm = seg.arm_index[side]
    transit = seg.check(cur, arm, q_base=q_open)          # the pre-grasp: no finger on the part
    try:
        pre = tool_line(seg.robot, side, q_open[arm], -distance * direction, distance, np.inf)[-1]
    except LineFailure as exc:
        return exc.why
    if transit.states(pre[None])[0]:     # named only if it is the last failure (the pairs cost a query)
        return lambda: f"every pre-grasp collides (last: {', '.join(transit.colliding_pairs(pre)[:3])})"
    try:
        line = tool_line(seg.robot, side, q_open[arm], -distance * direction, seg.params.cartesian_step,
                         seg.params.max_joint_jump)[::-1]
    except LineFailure as exc:
        return exc.why
    approach = seg.check(cur, arm, q_base=q_open, near=True, taking=(side,),     # open fingers clear of the part
                         near_sides=() if cur.holders else (side,))               # near the part's rest
    approach, verdict = seg.keep_or_relax(approach, lambda c: c.motion(line, locate=tighten),
                                          approach.samples(line), may_tighten=tighten)
    if not verdict.free:
        return "every approach line collides" + (f" ({', '.join(verdict.pairs[:3])})" if verdict.pairs else "")
    return line, approach

"""The scheduling pass (docs/motion.md, "Execution"): the planned segments re-timed for a controller, blended where
nothing happens at a boundary, the two arms overlapped where they do not need each other, and re-validated as emitted.

Input: the plan's :class:`EdgeMotion` records in order (the start, every edge, the finish), each segment timed on its
own and carrying the :class:`~.validity.SegmentCheck` it was planned under. Per edge:

1. *Stretches.* Consecutive segments that move the same joint groups (an arm with its fingers, or the joints of
   neither arm) and change no grasp (``grasp``, ``handover``, ``release``) are one stretch: one TOPP-RA
   parameterization over their joined rows, passing their boundaries at speed.
2. *Rows.* Each stretch is sampled every ``period`` s, its clock stretched to a whole number of periods, so that it
   starts and ends at rest on a row of the grid, exactly at its first and last configuration; its inner
   boundaries are the rows nearest the times its spline passes them.
3. *Overlap.* Each segment starts as soon as (a) the earlier stretches moving any of its joints have ended, (b) for
   a segment at the object (``lift``, ``transfer``, ``place``, ``approach``, ``retreat`` or a grasp change), every
   earlier segment at the object has ended (the object is where the segment expects it, and a hand that let go of
   it is clear before it moves again), and (c) for a grasp change,
   every earlier segment has ended (the taker closes on a part the giver holds still; the giver opens once the
   taker holds). An edge ends when all its segments have: its last row is the key posture, as before.
4. *Pieces.* The edge's rows are cut at every segment boundary; a piece where segments of both arms run lists both
   ``arms`` and each arm's ``tasks``. Its holding is that of the earliest running segment (no grasp changes while an
   earlier segment runs, by (c)), and it is validated over its emitted rows with the union of the running segments'
   checks (joints, carriers, free fingers, rests, the tighter margins), the idle joints where they are.

Where a piece fails that check the edge is scheduled again, repaired (:class:`Repair`): two stretches running in
it are put one after the other; a stretch with a failing corner is split into its segments (each at rest at its
ends; blending through the boundary row instead was slower than stopping there); a segment alone that fails (the other arm, done
early, in its way) makes the whole edge sequential. ``sequential`` asks for every segment alone, one
after another. :class:`MotionFailure` when a segment alone, after every earlier one, fails.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from ..io.robotfile import SIDES
from .records import EdgeMotion, MotionFailure, Segment
from .timing import parameterize, sample

GRASP_CHANGES = ("grasp", "handover", "release")
OBJECT_KINDS = GRASP_CHANGES + ("lift", "transfer", "place")   # the segments that move the object or change its hold
AT_OBJECT = OBJECT_KINDS + ("approach", "retreat")             # ... and the hands next to it


@dataclass
class Stretch:
    """Consecutive segments (``members``: their indices in the edge) of one joint group set (``columns``), timed as
    one: rows ``q``, ``qd``, ``qdd`` (N + 1, len(columns)), the tick of each member's end within it (``ends``), and the
    tick it starts at once scheduled (``start``)."""

    members: list[int]
    columns: np.ndarray
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    ends: list[int] | None = None
    start: int = 0

    @property
    def ticks(self) -> int:
        return len(self.q) - 1


def schedule(planner, motions: Sequence[EdgeMotion], period: float, sequential: bool = False) -> tuple[Segment, ...]:
    """The segments of ``motions`` on one clock, rows every ``period`` s with ``qd`` and ``qdd`` (see the module doc);
    ``planner``: the :class:`~.segments.SegmentPlanner` (limits, joint groups)."""
    out, tick = [], 0
    for motion in motions:
        if not motion.segments:
            continue
        pieces, ticks = schedule_edge(planner, motion.segments, period, sequential)
        for piece in pieces:
            t = (tick + np.rint(piece.t / period)) * period
            if out:
                piece = replace(piece, q=np.vstack([out[-1].q[-1:], piece.q[1:]]))
            out.append(replace(piece, t=t))
        tick += ticks
    return tuple(out)


def schedule_edge(planner, segments: Sequence[Segment], period: float, sequential: bool) -> tuple[list[Segment], int]:
    """The pieces of one edge (their ``t`` from 0) and its length in ticks, repaired where a piece fails its check
    along its emitted rows: two stretches that fail together are put one after the other, a corner that fails is
    blended through its boundary, then not at all; ``sequential``: every segment alone, one after another."""
    groups = joint_groups(planner, segments[0].q.shape[1])
    moved = [_moved_groups(groups, seg) for seg in segments]
    repair = Repair(blend=planner.params.blend_radius, split=set(range(len(segments))) if sequential else set(),
                    size=len(segments), overlap=not sequential)
    while True:
        stretches = _stretches(segments, moved, groups, repair.split)
        for stretch in stretches:
            _time(planner, segments, stretch, period, repair.blend)
        _place(segments, stretches, repair)
        pieces, running, ticks = _pieces(planner, segments, stretches, period)
        failed = next((k for k, p in enumerate(pieces) if not _valid(p)), None)
        if failed is None:
            return pieces, ticks
        if not repair.fix(stretches, running[failed]):
            raise MotionFailure("timing at the control period", f"the rows of {pieces[failed].kind} resampled at "
                                f"{pieces[failed].t[0]:.2f} s collide however they are scheduled")


@dataclass
class Repair:
    """What an edge's schedule keeps from failing pieces: ``after`` (stretch members -> the members of the stretches
    it waits for), the corners' ``blend`` radius (rad), the segments that start a stretch of their own (``split``),
    ``overlap`` at all."""

    blend: float
    split: set
    size: int                      # the edge's segments
    overlap: bool = True
    after: dict = field(default_factory=dict)

    def fix(self, stretches: list[Stretch], running: list[int]) -> bool:
        """Change the schedule so that the failing piece (its ``running`` segments) runs otherwise; False when nothing
        is left to change (every segment alone, one after another)."""
        owners = [s for s in stretches if set(s.members) & set(running)]
        if len(owners) > 1:
            later = max(owners, key=lambda s: s.members[0])
            self.after.setdefault(tuple(later.members), set()).update(
                tuple(s.members) for s in owners if s is not later)
            return True
        members = tuple(owners[0].members)
        if len(members) > 1:
            self.split.update(members)
            return True
        if self.overlap or len(self.split) < self.size:     # the other arm, done early, is in the way: sequential
            self.overlap, self.split = False, set(range(self.size))
            return True
        return False


def joint_groups(planner, nq: int) -> dict[str, np.ndarray]:
    """The joint groups of the robot: each side's arm and fingers, and ``other`` (every joint of neither)."""
    groups = {s: np.asarray(planner.hand_index[s]) for s in SIDES}
    groups["other"] = np.setdiff1d(np.arange(nq), np.concatenate(list(groups.values())))
    return groups


def _moved_groups(groups: dict[str, np.ndarray], seg: Segment) -> frozenset[str]:
    """The joint groups whose joints change along ``seg``'s rows (or that its check moves)."""
    changed = np.abs(seg.q - seg.q[0]).max(axis=0) > 0
    if seg.check is not None:
        changed[np.asarray(seg.check.active)] = True
    return frozenset(g for g, cols in groups.items() if len(cols) and changed[cols].any())


def _stretches(segments, moved, groups, split: set) -> list[Stretch]:
    """Runs of consecutive segments with the same moved groups and no grasp change among them (a segment of
    ``split`` starts its own)."""
    out: list[Stretch] = []
    for k, seg in enumerate(segments):
        prev = segments[k - 1] if k else None
        if (out and k not in split and moved[k] == moved[k - 1] and seg.kind not in GRASP_CHANGES
                and prev.kind not in GRASP_CHANGES):
            out[-1].members.append(k)
            continue
        cols = np.sort(np.concatenate([groups[g] for g in sorted(moved[k])] or [np.zeros(0, int)])).astype(int)
        out.append(Stretch([k], cols))
    return out


def _time(planner, segments, stretch: Stretch, period: float, blend: float) -> None:
    """TOPP-RA over the stretch's joined rows, sampled every ``period`` (each member at least one period long); the
    rows within ``blend`` rad of an inner boundary are left out, so that the spline rounds the corner there."""
    cols = stretch.columns
    rows = [segments[stretch.members[0]].q[:1, cols]]
    for k in stretch.members:
        rows.append(segments[k].q[1:, cols])
    corners = np.cumsum([len(r) for r in rows])[1:-1] - 1       # the inner boundaries' vertices
    rows = np.vstack(rows)
    keep = np.ones(len(rows), bool)
    for c in corners:
        keep &= np.linalg.norm(rows - rows[c], axis=1) >= blend
    keep[[0, -1]] = True
    try:
        timed = parameterize(rows[keep], planner.v_max[cols], planner.a_max[cols], planner.params.limit_scale,
                             subdivide=4, bounds=(planner.lower[cols], planner.upper[cols]))
        q, qd, qdd, n, _ = sample(timed, period, planner.v_max[cols], planner.a_max[cols], ticks=len(stretch.members))
    except ValueError as exc:
        raise MotionFailure(f"timing at the control period ({segments[stretch.members[0]].kind})", str(exc)) from None
    ends, last = [], 0
    for j, c in enumerate(corners):
        tick = last + 1 + int(np.argmin(np.linalg.norm(q[last + 1:] - rows[c], axis=1)))
        last = int(np.clip(tick, last + 1, n - (len(corners) - j)))
        ends.append(last)
    stretch.q, stretch.qd, stretch.qdd, stretch.ends = q, qd, qdd, ends + [n]


def _place(segments, stretches: list[Stretch], repair: Repair) -> None:
    """Each stretch's start tick: as soon as the rules of the module doc and the ``repair`` allow (after every earlier
    one without overlap)."""
    end_of: dict[int, int] = {}          # segment index -> its end tick
    for j, stretch in enumerate(stretches):
        offsets = [0] + stretch.ends[:-1]
        waits = repair.after.get(tuple(stretch.members), set())
        start = 0
        for k, offset in zip(stretch.members, offsets):
            needs = _needs(segments, stretches[:j], stretch, k) if repair.overlap else list(end_of)
            for i in needs:
                start = max(start, end_of[i] - offset)
        for s in stretches[:j]:
            if tuple(s.members) in waits:
                start = max(start, end_of[s.members[-1]])
        stretch.start = start
        for k, end in zip(stretch.members, stretch.ends):
            end_of[k] = stretch.start + end


def _needs(segments, earlier: list[Stretch], stretch: Stretch, k: int) -> list[int]:
    """The earlier segments (indices) segment ``k`` of ``stretch`` waits for (rules (a) to (c) of the module doc)."""
    kind = segments[k].kind
    out = [s.members[-1] for s in earlier if np.intersect1d(s.columns, stretch.columns).size]
    before = [i for s in earlier for i in s.members]
    if kind in GRASP_CHANGES:
        out += before
    elif kind in AT_OBJECT:
        out += [i for i in before if segments[i].kind in AT_OBJECT]
    return out


def _pieces(planner, segments, stretches: list[Stretch], period: float) -> tuple[list[Segment], list, int]:
    """The edge's rows cut at every segment boundary into pieces (``t`` in s from 0), the segments running in each,
    and the edge's ticks."""
    total = max(s.start + s.ticks for s in stretches)
    q = np.tile(segments[0].q[0], (total + 1, 1))
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    span = {}
    for stretch in sorted(stretches, key=lambda s: s.start):
        a, b = stretch.start, stretch.start + stretch.ticks
        q[a:b + 1, stretch.columns] = stretch.q
        q[b + 1:, stretch.columns] = stretch.q[-1]
        qd[a:b + 1, stretch.columns], qdd[a:b + 1, stretch.columns] = stretch.qd, stretch.qdd
        for k, s0, s1 in zip(stretch.members, [0] + stretch.ends[:-1], stretch.ends):
            span[k] = (a + s0, a + s1)
    cuts = sorted({0, total} | {v for ab in span.values() for v in ab})
    pieces, runs = [], []
    for a, b in zip(cuts[:-1], cuts[1:]):
        running = [k for k in range(len(segments)) if span[k][0] <= a and span[k][1] >= b]
        pieces.append(_piece(planner, [segments[k] for k in running], np.arange(a, b + 1) * period,
                             q[a:b + 1], qd[a:b + 1], qdd[a:b + 1]))
        runs.append(running)
    return pieces, runs, total


def _piece(planner, running: list[Segment], t, q, qd, qdd) -> Segment:
    """One piece: the running segments (in the edge's order; the first gives the holding) over rows ``q``; where a
    hand holds the object still on the fixtures (set down by a later segment while this one runs), the clearance
    it keeps there is the piece's ``object_fixture`` margin, as the planner records it (``held_at_rest``)."""
    first = running[0]
    arms = tuple(s for s in SIDES if any(s in seg.arms for seg in running))
    tasks = {s: next(seg.kind for seg in running if s in seg.arms) for s in arms} if len(running) > 1 else {}
    margins: dict[str, float] = {}
    for seg in running:
        for c, m in seg.margins.items():
            margins[c] = min(margins.get(c, np.inf), m)
    why = [seg.margins_why for seg in running if seg.margins_why]
    resting = planner.held_at_rest(first.holding, q)
    if resting is not None and resting < margins.get("object_fixture", np.inf):
        margins["object_fixture"] = resting
        why.append(f"object_fixture {resting * 1000:.1f} mm: the held object rests on the fixtures here (a hand "
                   "holds it still while the other moves)")
    why = "; ".join(dict.fromkeys(why))
    kind = next((seg.kind for seg in running if seg.kind in AT_OBJECT), first.kind)   # a transit's arm: in tasks
    check = _combined_check(planner, running, q, margins)
    return Segment(kind, arms, first.holding, None if first.holding else first.T_world_object, t, q, margins,
                   why if margins else "", qd, qdd, tasks, check)


def _combined_check(planner, running: list[Segment], q: np.ndarray, margins: dict[str, float]):
    """The check of rows ``q`` where the ``running`` segments move at once: the union of their checks (the first's
    holding; the object, where no running segment carries it, in a still holder's hand at the first row, or where
    it rests), the joints not moving where they are in the first row, the piece's ``margins``; None where a segment
    has no check (a test double's)."""
    checks = [seg.check for seg in running]
    if any(c is None for c in checks):
        return None
    holding = running[0].holding
    T_world_object = running[0].T_world_object
    if holding:
        side = next(s for s in SIDES if s in holding)
        T_world_object = planner.robot.tool_pose(side, q[:1])[0] @ np.linalg.inv(holding[side].T_object_tool)
    changed = np.flatnonzero(np.abs(q - q[0]).max(axis=0) > 0)
    active = np.unique(np.concatenate([np.asarray(c.active) for c in checks] + [changed])).astype(int)
    carriers = {s: T for c in checks for s, T in c.carriers.items()}
    for c in checks:
        for k, m in c.margins.items():
            margins = {**margins, k: min(margins.get(k, np.inf), m)}
    base = checks[0]
    return replace(base, q_base=q[0].copy(), active=active, carriers=carriers,
                   T_world_object=None if carriers else T_world_object,
                   fingers_free=tuple(dict.fromkeys(f for c in checks for f in c.fingers_free)),
                   rests=tuple(r for c in checks for r in c.rests), taking=tuple(dict.fromkeys(
                       s for c in checks for s in c.taking)), near=any(c.near for c in checks),
                   near_sides=tuple(dict.fromkeys(s for c in checks for s in c.near_sides)), margins=margins,
                   margins_why="; ".join(dict.fromkeys(c.margins_why for c in checks if c.margins_why)), checks=0)


def _valid(piece: Segment) -> bool:
    """Whether the piece's rows keep its check along every straight line between them (no check: not judged here)."""
    check = piece.check
    return check is None or check.motion(piece.q[:, check.active]).free

"""The claims about a document's ``motion`` (docs/contract.md, "The plan's motion"; docs/check.md).

The rows are swept densely: between two rows the robot moves on the straight line in joint
space, sampled so that no joint moves more than ``sweep_step`` (0.01 rad) from one swept
configuration to the next, and each configuration is checked for collisions in the context of
its segment (who holds the object, where it rests). Between them, :mod:`.clearance` proves each
clearance class at or above its margin all along the straight pieces (``motion.clearance.<class>``).
"""

from __future__ import annotations

import math

import numpy as np

from ..io.robotfile import SIDES
from ..poses import invert
from .cell import Cell, Tally
from .classes import CLASSES, gripping_sides
from .clearance import Clearances, SegmentClearance
from .document import SegmentDoc
from .steps import fingers_claim, joint_limits_claim

KINDS = {"transit", "approach", "grasp", "lift", "transfer", "handover", "release", "retreat", "place"}


def check_motion(cell: Cell, tally: Tally) -> tuple[list, list] | None:
    """Every ``motion.*`` claim; the rows (per segment, (K, nq) in the check robot's joint order) and the document's
    column of each joint, for :mod:`.controller`; None when the motion's form is broken."""
    motion, robot, params = cell.doc.motion, cell.robot, cell.params
    segments = motion.segments
    if not _form_claim(cell, tally):
        return None
    column = [motion.joint_names.index(n) for n in robot.names]
    rows = [np.asarray(s.q, dtype=float)[:, column] for s in segments]
    _time_and_continuity(tally, segments, rows, params)
    if cell.doc.is_plan:
        _initial_claim(cell, tally, rows[0][0])
        _steps_claim(cell, tally, rows)
    for i, (seg, q) in enumerate(zip(segments, rows)):
        bad = [k for k in range(len(q)) if not joint_limits_claim(Tally(), robot, q[k], params, "", {})]
        tally.claim(not bad, "motion.joint_limits", f"{len(bad)} rows outside the URDF limits, first at t = "
                    f"{seg.t[bad[0]]:.3f} s" if bad else "", segment=i)
    _rate_claims(cell, tally, segments, rows)
    if cell.doc.is_plan:
        _holding_claims(cell, tally, segments, rows)
    sweep(cell, tally, segments, rows)
    if cell.doc.is_plan:
        _retreat_claim(cell, tally, segments, rows)
    return rows, column


def _form_claim(cell: Cell, tally: Tally) -> bool:
    motion, names = cell.doc.motion, cell.robot.names
    problems = []
    if sorted(motion.joint_names) != sorted(names):
        problems.append(f"joint_names lack {sorted(set(names) - set(motion.joint_names))} and name "
                        f"{sorted(set(motion.joint_names) - set(names))} or repeat some; they must be every non-fixed "
                        "joint of the URDF once")
    if not motion.segments:
        problems.append("there are no segments")
    for i, s in enumerate(motion.segments):
        if s.kind not in KINDS:
            problems.append(f"segment {i} has kind {s.kind!r}, not one of {sorted(KINDS)}")
        for side, task in s.tasks.items():
            if task not in KINDS:
                problems.append(f"segment {i} gives the {side} arm the task {task!r}, not one of {sorted(KINDS)}")
        if len(s.t) != len(s.q) or not len(s.t):
            problems.append(f"segment {i} has {len(s.t)} times and {len(s.q)} rows")
        if any(len(row) != len(motion.joint_names) for row in s.q):
            problems.append(f"segment {i} has rows that are not {len(motion.joint_names)} values long")
        if cell.doc.is_plan and not s.holding and s.T_world_object is None:
            problems.append(f"segment {i} holds nothing and gives no object_pose (where the object rests)")
    return tally.claim(not problems, "motion.form", "; ".join(problems[:5]))


def _time_and_continuity(tally: Tally, segments, rows, params) -> None:
    for i, s in enumerate(segments):
        steps = np.diff(s.t)
        tally.claim(np.all(steps > 0), "motion.time", f"t does not rise strictly (from {s.t[np.argmin(steps)]:.6g} s "
                    f"by {np.min(steps, initial=0):.3g} s)" if len(steps) else "", segment=i)
        if i:
            back = segments[i - 1].t[-1] - s.t[0]
            tally.claim(back <= 0, "motion.time", f"starts at t = {s.t[0]:.6g} s, before the previous segment ends "
                        f"({segments[i - 1].t[-1]:.6g} s)", segment=i)
            jump = float(np.max(np.abs(rows[i][0] - rows[i - 1][-1])))
            tally.claim(jump <= params.row_match, "motion.continuity",
                        f"its first row is {jump:.4g} (rad or m) from the row that ended segment {i - 1}", segment=i)


def _initial_claim(cell: Cell, tally: Tally, first: np.ndarray) -> None:
    robot, initial = cell.robot, cell.doc.initial_q
    expected = robot.home.copy()
    source = "the robot description's home"
    if initial is not None:
        source = "the initial configuration"
        for name, value in initial.items():
            expected[robot.index(name)] = value
    else:
        tally.notes.append("the document records no initial_q; the motion's first row was compared with the "
                           "robot's home (give --initial-q if the plan was made with another)")
    off = np.abs(first - expected)
    worst = int(np.argmax(off))
    tally.claim(off[worst] <= cell.params.row_match, "motion.initial",
                f"the first row is not {source}: {robot.names[worst]} is {first[worst]:.6g}, not {expected[worst]:.6g}")


def _steps_claim(cell: Cell, tally: Tally, rows) -> None:
    """``motion.steps``: every step's q is a row where one segment ends and the next begins, in order."""
    robot, steps = cell.robot, cell.doc.steps
    boundaries = [r[-1] for r in rows[:-1]]
    position = 0
    for k, step in enumerate(steps):
        if any(n not in step.q for n in robot.names):
            continue
        q = np.array([step.q[n] for n in robot.names])
        found = next((b for b in range(position, len(boundaries))
                      if np.max(np.abs(boundaries[b] - q)) <= cell.params.row_match), None)
        tally.claim(found is not None, "motion.steps", f"step {step.name!r}'s q is no boundary between two segments "
                    f"at or after segment {position}", step=k, step_name=step.name)
        if found is not None:
            position = found + 1


def _rate_claims(cell: Cell, tally: Tally, segments, rows) -> None:
    """Velocities between rows (URDF limits) and accelerations from second divided differences (description)."""
    robot, slack = cell.robot, 1.0 + cell.params.rate_slack
    t = np.concatenate([s.t for s in segments])
    q = np.vstack(rows)
    owner = np.concatenate([[i] * len(s.t) for i, s in enumerate(segments)])
    keep = np.concatenate([[True], np.diff(t) > 0])          # a boundary row repeated at the same time is one row
    t, q, owner = t[keep], q[keep], owner[keep]
    if len(t) < 2:
        return
    dt = np.diff(t)[:, None]
    v = np.diff(q, axis=0) / dt
    ratio = np.abs(v) / robot.velocity
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    tally.claim(ratio[k, j] <= slack, "motion.velocity",
                f"{robot.names[j]} moves at {abs(v[k, j]):.4g} between t = {t[k]:.4f} and {t[k + 1]:.4f} s, over its "
                f"limit {robot.velocity[j]:.4g} (URDF)", segment=int(owner[k + 1]))
    if robot.acceleration is None:
        tally.notes.append(f"the robot description {cell.spec.path} has no [acceleration_limits]: accelerations "
                           "were not checked")
        return
    if len(t) < 3:
        return
    a = 2 * np.diff(v, axis=0) / (t[2:] - t[:-2])[:, None]
    ratio = np.abs(a) / robot.acceleration
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    tally.claim(ratio[k, j] <= slack, "motion.acceleration",
                f"{robot.names[j]} accelerates at {abs(a[k, j]):.4g} around t = {t[k + 1]:.4f} s, over its limit "
                f"{robot.acceleration[j]:.4g} ([acceleration_limits])", segment=int(owner[k + 1]))


def _object_pose(cell: Cell, seg: SegmentDoc, side: str | None = None) -> np.ndarray:
    """The object's pose after ``robot.frames(q)``: carried by ``side`` (default the first holder) or at rest."""
    if not seg.holding:
        return seg.T_world_object
    side = side or next(s for s in SIDES if s in seg.holding)
    return cell.robot.tool_pose(side) @ invert(seg.holding[side].T_object_tool)


def _holding_claims(cell: Cell, tally: Tally, segments, rows) -> None:
    """Fingers at the jaw width, grasps kept from segment to segment, the object where it was at each boundary."""
    robot, params = cell.robot, cell.params
    for i, (seg, q) in enumerate(zip(segments, rows)):
        for side, grasp in seg.holding.items():
            bad = [k for k in range(len(q)) if not fingers_claim(Tally(), robot, q[k], side, grasp, params, "", {})]
            tally.claim(not bad, "motion.fingers", f"the {side} fingers are not at the jaw width {grasp.width:.6g} m "
                        f"in {len(bad)} rows, first at t = {seg.t[bad[0]]:.3f} s" if bad else "", segment=i)
        if seg.holding and seg.T_world_object is not None:
            robot.frames(q[0])
            off = cell.displacement(_object_pose(cell, seg), seg.T_world_object)
            tally.claim(off <= params.two_hands, "motion.rigid", f"at its first row the holding tool puts the object "
                        f"{off * 1000:.3f} mm from the segment's object_pose", segment=i)
        if not i:
            continue
        prev = segments[i - 1]
        for side in (s for s in SIDES if s in prev.holding and s in seg.holding):
            a, b = prev.holding[side], seg.holding[side]
            changed = (np.max(np.abs(a.T_object_tool - b.T_object_tool)) > params.same_grasp
                       or abs(a.width - b.width) > params.same_grasp)
            tally.claim(not changed, "motion.rigid", f"the {side} arm holds the object in segments {i - 1} and {i} "
                        "with different grasps: the object would move in the hand", segment=i)
        robot.frames(rows[i - 1][-1])
        before = _object_pose(cell, prev)
        robot.frames(q[0])
        after = _object_pose(cell, seg)
        off = cell.displacement(before, after)
        tally.claim(off <= params.two_hands, "motion.object_continuity",
                    f"the object is {off * 1000:.3f} mm from where segment {i - 1} left it", segment=i)


def _exempt_fingers(cell: Cell, segments, i: int) -> set[int]:
    """Robot shapes that may touch the object in segment ``i``: the fingers of the hands that take, hold or release it."""
    sides = gripping_sides(segments, i)
    return set().union(*(cell.robot.fingers[s] for s in sides)) if sides else set()


def sweep(cell: Cell, tally: Tally, segments, rows, curve=None, prefix: str = "motion") -> None:
    """Collisions along the motion, every ``sweep_step`` of joint travel: along the straight lines between rows, or
    along ``curve`` (:class:`~.controller.Curve`, the controller's interpolation) with claims named ``prefix``."""
    params, doc = cell.params, cell.doc
    claims = ["self_collision", "robot_fixture_collision"]
    if doc.is_plan:
        claims += ["object_robot_collision", "object_fixture_collision", "two_hands"]
    fail = _Failures()
    samples = 0
    clear = Clearances(cell.world)
    for i, (seg, q) in enumerate(zip(segments, rows)):
        exempt = _exempt_fingers(cell, segments, i) if doc.is_plan else set()
        resting_here = [seg.T_world_object] if not seg.holding and seg.T_world_object is not None else []
        swept = list(_swept(q, seg.t, params.sweep_step)) if curve is None else curve.swept(i, params.sweep_step)
        samples += len(swept)
        if curve is not None:
            curve.visit(cell, tally, i, swept)

        def collisions(k: int, seg=seg, exempt=exempt, resting_here=resting_here) -> None:
            """The collision claims at swept configuration ``k``, the robot placed there by the clearance pass (the
            failures found at the same configuration of the segment before, replayed)."""
            known = cell.found.setdefault((i, swept[k][0].tobytes()), {})
            if "collisions" not in known:
                cell.world.set_configuration(swept[k][0])
                found = known["collisions"] = []
                record = lambda claim, _i, _t, detail: found.append((claim, detail))  # noqa: E731
                _robot_collisions(cell, record, i, swept[k][1])
                if doc.is_plan:
                    _object_collisions(cell, record, seg, i, swept[k][1], exempt, resting_here)
            for claim, detail in known["collisions"]:
                fail(claim, i, swept[k][1], detail)

        place = (lambda _q, seg=seg: cell.world.place_object(_object_pose(cell, seg))) if doc.is_plan else \
            (lambda _q: None)
        pieces = SegmentClearance if curve is None else curve.clearance
        pieces(cell, segments, i, q, seg.t, clear, place).run(np.array([s[0] for s in swept]),
                                                              np.array([s[1] for s in swept]), collisions)
    for claim in claims:
        if f"motion.{claim}" in fail.first:
            i, t, detail = fail.first[f"motion.{claim}"]
            tally.claim(False, f"{prefix}.{claim}", f"{fail.counts[f'motion.{claim}']} of {samples} swept "
                        f"configurations; first at t = {t:.4f} s: {detail}", segment=i)
        else:
            tally.claim(True, f"{prefix}.{claim}", "")
    along = "joint travel" if curve is None else "joint travel along the controller's interpolation"
    tally.notes.append(f"the {'motion' if curve is None else 'controller trajectory'} was swept at {samples} "
                       f"configurations (every {params.sweep_step:g} rad of {along})")
    _clearance_claims(cell, tally, clear, prefix)


def _clearance_claims(cell: Cell, tally: Tally, clear: Clearances, prefix: str = "motion") -> None:
    """``<prefix>.clearance.<class>``: every judged pair of the class at or above its margin all along the motion."""
    for c, name in enumerate(CLASSES):
        if clear.judged[c]:
            segment, detail = clear.failure[c] or (None, "")
            near = clear.nearest[c]
            if detail and near is not None:
                detail += (f"; the smallest {name} clearance found is {near.distance * 1000:.3f} mm, between "
                           f"{near.shapes[0]} and {near.shapes[1]} at t = {near.t:.4f} s (segment {near.segment})")
            tally.claim(clear.failure[c] is None, f"{prefix}.clearance.{name}", detail, segment=segment)
    tally.notes.append(f"the {prefix} clearances were bounded between {clear.samples} configurations ({clear.added} "
                       f"added by halving pieces) with {clear.queries} python-fcl distance queries"
                       + (f" ({clear.reused} more answered by those at the same configurations before)"
                          if clear.reused else ""))
    if prefix != "motion":
        tally.controller_clearance = clear.to_json()
        return
    tally.clearance = clear.to_json()
    margins = cell.doc.margins
    unknown = sorted({c for s in cell.doc.motion.segments for c in s.margins} - set(CLASSES))
    if unknown:
        tally.notes.append(f"segment margins name unknown classes {unknown}: ignored")
    if margins is None:
        tally.notes.append("the plan records no margins (an older plan): every clearance class was judged against 0, "
                           "contact only")
        return
    unknown, missing = sorted(set(margins) - set(CLASSES)), [c for c in CLASSES if c not in margins]
    if unknown:
        tally.notes.append(f"the plan's margins name unknown classes {unknown}: ignored")
    if missing:
        tally.notes.append(f"the plan's margins lack {missing}: judged against 0 (contact only)")


class _Failures:
    """The sweep's failures: per claim, the first (segment index, time s, detail) and how many configurations fail."""

    def __init__(self):
        self.first: dict[str, tuple] = {}
        self.counts: dict[str, int] = {}

    def __call__(self, claim: str, i: int, t: float, detail: str) -> None:
        self.counts[claim] = self.counts.get(claim, 0) + 1
        self.first.setdefault(claim, (i, t, detail))


def _swept(q: np.ndarray, t: np.ndarray, sweep_step: float):
    """The swept configurations of one segment's rows ``q`` (K, nq) at times ``t`` (K,) s, with their times: the first
    row, then every line between rows in ``n`` equal steps of at most ``sweep_step`` rad on any joint."""
    for k in range(len(q)):
        if k == 0:
            yield q[0], t[0]
            continue
        n = max(1, math.ceil(float(np.max(np.abs(q[k] - q[k - 1]))) / sweep_step))
        for f in np.arange(1, n + 1) / n:
            yield q[k - 1] + (q[k] - q[k - 1]) * f, t[k - 1] + (t[k] - t[k - 1]) * f


def _robot_collisions(cell: Cell, fail: _Failures, i: int, ts: float) -> None:
    """The robot at the world's configuration against itself and the fixtures."""
    world, robot = cell.world, cell.robot
    pairs = world.self_collisions()
    if pairs:
        fail("motion.self_collision", i, ts, ", ".join(
            f"{robot.shapes[a].name}/{robot.shapes[b].name}" for a, b in pairs[:3]))
    hits = world.robot_fixture_collisions()
    if hits:
        fail("motion.robot_fixture_collision", i, ts, ", ".join(
            f"{robot.shapes[a].name}/{world.fixtures[f].name}" for a, f in hits[:3]))


def _object_collisions(cell: Cell, fail: _Failures, seg: SegmentDoc, i: int, ts: float, exempt: set,
                       resting_here: list) -> None:
    """The object where segment ``seg`` puts it at the world's configuration: the two hands agreeing on it, against
    the robot (the fingers ``exempt`` aside) and the fixtures (touching only near a rest, sinking at most the
    allowance)."""
    world, params = cell.world, cell.params
    T = _object_pose(cell, seg)
    if len(seg.holding) == 2:
        off = cell.displacement(_object_pose(cell, seg, "right"), _object_pose(cell, seg, "left"))
        if off > params.two_hands:
            fail("motion.two_hands", i, ts, f"the hands disagree on the object by {off * 1000:.3f} mm")
    world.place_object(T)
    links = sorted(world.object_robot_collisions() - exempt)
    if links:
        fail("motion.object_robot_collision", i, ts, "the object touches " + ", ".join(world.shape_names(links[:3])))
    touching = world.object_fixture_collisions()
    if touching:
        near = resting_here or [R for R in cell.rest_poses if cell.displacement(T, R) <= params.rest_reach]
        names = ", ".join(world.fixtures[f].name for f in sorted(touching))
        if not near:
            fail("motion.object_fixture_collision", i, ts, f"the object touches {names} away from any rest")
        else:
            rest = cell.rest(T)
            if rest.gap < -cell.contact["sink_allowance"]:
                fail("motion.object_fixture_collision", i, ts, f"the object sinks {-rest.gap * 1000:.3f} mm "
                     f"into {names}, deeper than the allowance")


def _retreat_claim(cell: Cell, tally: Tally, segments, rows) -> None:
    """``motion.retreated``: the motion ends with no hand on the object, the object at the goal, every link clear of it."""
    last, params = segments[-1], cell.params
    if last.holding or last.T_world_object is None:
        tally.claim(False, "motion.retreated", f"the last segment ({last.kind}) still holds the object",
                    segment=len(segments) - 1)
        return
    off = cell.displacement(last.T_world_object, cell.doc.T_world_goal)
    cell.world.set_configuration(rows[-1][-1])
    cell.world.place_object(last.T_world_object)
    clearance = cell.world.object_robot_distance()
    tally.claim(last.kind in ("retreat", "transit") and off <= params.two_hands and clearance >= params.retreat_clearance,
                "motion.retreated", f"the motion ends with a {last.kind} segment; the object is {off * 1000:.3f} mm "
                "from the goal and the nearest robot link "
                f"{clearance * 1000:.2f} mm from it (at least {params.retreat_clearance * 1000:g} mm)",
                segment=len(segments) - 1)

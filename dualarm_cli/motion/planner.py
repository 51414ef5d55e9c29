"""The motion planner of the manipulation graph's edges (docs/motion.md).

:class:`MotionPlanner` turns two consecutive key postures into timed segments. On an edge
``before -> after`` the arms that let go release first (fingers open, retreat along the
approach axis, transit home), then the arms that keep their grasp carry the object (lift
off a resting support, transfer, set down on a resting support), then the arms that take
it approach and close (transit to the pre-grasp, approach along the approach axis, close).
Every arm not moving holds still; when a single-arm transit or transfer finds no path, it
is planned again with the other (idle, at home) arm allowed to move out of the way and back.

Paths come from :mod:`.paths` (OMPL), straight segments from :mod:`.cartesian`, timing
from :mod:`.timing` (TOPP-RA); validity from :class:`~.validity.SegmentCheck`. Joint values
in radians (metres for fingers), poses (4, 4) in metres, times in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..io.robotfile import SIDES
from ..params import ContactParams, IKParams, MotionParams
from ..robot.collision import CollisionChecker
from ..robot.ik import solve_ik
from ..robot.model import Robot
from .cartesian import LineFailure, interpolate_poses, slerp_poses, solve_along, tool_line
from .paths import plan_path, solve_box
from .records import EdgeMotion, Grip, MotionFailure, Segment
from .timing import time_polyline
from .validity import SegmentCheck, densify, sweep_free

_UP = np.array([0.0, 0.0, 1.0])   # the lift direction without a contact model (horizontal supports)


def _approach_directions(approach: np.ndarray, closing: np.ndarray) -> list[np.ndarray]:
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


@dataclass
class _Cursor:
    """The motion being built: the current full configuration, the holders, the resting pose, the segments."""

    q: np.ndarray
    holders: dict[str, Grip]
    T_world_object: np.ndarray | None     # where the object is while no moving arm carries it
    segments: list[Segment] = field(default_factory=list)


class MotionPlanner:
    """Motions of one robot in one scene (with the object of ``grasps``, the grasp sets of its database).

    ``checker``: the robot layer's :class:`CollisionChecker` of the scene (with the object's
    mesh when there is an object); ``grasps``: side -> grasp set (``T_object_tool`` (N, 4, 4),
    ``width`` (N,)), or None for motions without an object; ``seed`` seeds OMPL.
    """

    def __init__(self, robot: Robot, checker: CollisionChecker, grasps: Mapping | None = None,
                 params: MotionParams = MotionParams(), seed: int = 0, support=None,
                 contact: ContactParams = ContactParams()):
        self.support = support      # the contact model's Fixtures (world frame): lift normals, sink near rests
        self.contact = contact
        self.q_initial: np.ndarray | None = None   # the robot's configuration (nq,) before the plan (None: home)
        self.robot = robot
        self.checker = checker
        self.grasps = grasps
        self.params = params
        self.seed = int(seed)
        self.queries = 0          # joint-space queries (transits, transfers)
        self.ompl_queries = 0     # ... of which the straight joint line was not free
        model = robot.model
        self.lower, self.upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        self.v_max = model.velocityLimit.copy()
        names = robot.joint_names()
        self.a_max = np.array([robot.spec.acceleration_limits.get(n, np.inf) for n in names])
        self.arm_index = {s: robot.arms[s].q_index for s in SIDES}
        self.hand_index = {s: np.concatenate([robot.arms[s].q_index, robot.finger_index[s]]) for s in SIDES}
        self._normals: dict[tuple, np.ndarray] = {}   # lift directions by (rest pose, contact settings)

    # -- the edge interface ------------------------------------------------------------------

    def edge(self, before, after) -> EdgeMotion:
        """The motion from key posture ``before`` to ``after`` (``planning.postures.KeyPosture``)."""
        cur = _Cursor(self.configuration(before), self._grips(before), before.T_world_object)
        release = [s for s in SIDES if s in before.arms and (s not in after.arms
                                                               or before.arms[s].grasp != after.arms[s].grasp)]
        carry = [s for s in SIDES if s in before.arms and s in after.arms and s not in release]
        take = [s for s in SIDES if s in after.arms and s not in carry]
        where = f"{before.name} -> {after.name}"
        for s in release:
            self._release(cur, s, home=s not in take, where=where)
        if carry:
            self._carry(cur, carry, before, after, where)
        cur.T_world_object = after.T_world_object
        for s in take:
            self._take(cur, s, after, where)
        return self._close(cur, self.configuration(after), where)

    def begin(self, first) -> EdgeMotion:
        """:meth:`start` from :attr:`q_initial` (the robot's initial configuration; home when None): the manipulation
        graph plans it for the path it is about to accept and drops a pick posture it cannot reach."""
        return self.start(self.robot.q_home if self.q_initial is None else self.q_initial, first)

    def start(self, q_initial: np.ndarray, first) -> EdgeMotion:
        """From the full configuration ``q_initial`` (nq,) into the first key posture (the pick)."""
        cur = _Cursor(np.asarray(q_initial, float).copy(), {}, first.T_world_object)
        home = self.robot.q_home
        takers = [s for s in SIDES if s in first.arms]
        others = np.setdiff1d(np.flatnonzero(np.abs(cur.q - home) > 1e-12),
                              np.concatenate([self.hand_index[s] for s in takers] or [np.zeros(0, int)]))
        if len(others):
            self._transit(cur, others, home[others], "transit", tuple(s for s in SIDES if s not in takers),
                          f"initial configuration -> home of the arms that do not pick")
        for s in takers:
            self._take(cur, s, first, f"initial configuration -> {first.name}")
        return self._close(cur, self.configuration(first), f"initial configuration -> {first.name}")

    def finish(self, last) -> EdgeMotion:
        """From the last key posture (the place): every holding arm releases, retreats and goes home."""
        cur = _Cursor(self.configuration(last), self._grips(last), last.T_world_object)
        for s in SIDES:
            if s in last.arms:
                self._release(cur, s, home=True, where=f"{last.name} -> home")
        return EdgeMotion(tuple(cur.segments))

    def transit(self, q_start: np.ndarray, q_goal: np.ndarray, active: np.ndarray, time_limit: float,
                arms: tuple[str, ...]) -> EdgeMotion:
        """A transit (no object) of the joints ``active`` from full configuration ``q_start`` to ``q_goal``."""
        cur = _Cursor(np.asarray(q_start, float).copy(), {}, None)
        self._transit(cur, active, np.asarray(q_goal, float)[active], "transit", arms, "start -> goal",
                      time_limit=time_limit, out_of_the_way=False)
        return EdgeMotion(tuple(cur.segments))

    # -- configurations ----------------------------------------------------------------------

    def configuration(self, posture) -> np.ndarray:
        """The full configuration (nq,) of a key posture: holding arms and fingers at their grasps, the rest at home."""
        q_arm = {s: a.q for s, a in posture.arms.items()}
        width = {s: float(self.grasps[s].width[a.grasp]) for s, a in posture.arms.items()}
        return self.robot.configuration(q_arm, width, n=1)[0]

    def _grips(self, posture) -> dict[str, Grip]:
        return {s: Grip(self.grasps[s].T_object_tool[a.grasp], float(self.grasps[s].width[a.grasp]), a.grasp)
                for s, a in posture.arms.items()}

    def _fingers(self, side: str, width: float) -> np.ndarray:
        return self.robot.finger_values(side, width)[0]

    def _open_width(self, side: str, width: float) -> float:
        return min(width + self.params.finger_margin, self.robot.spec.arms[side].gripper.max_width)

    def _approach_world(self, side: str, q: np.ndarray) -> np.ndarray:
        """The approach axis of the ``side`` tool in the world (3,) at full configuration ``q``."""
        T = self.robot.tool_pose(side, q[None])[0]
        return T[:3, :3] @ self.robot.spec.arms[side].gripper.approach_axis

    # -- the pieces of an edge ---------------------------------------------------------------

    def _check(self, cur: _Cursor, active, carriers=(), fingers_free=(), rests=(), q_base=None) -> SegmentCheck:
        return SegmentCheck(self.checker, (cur.q if q_base is None else q_base).copy(), np.asarray(active),
                            {s: np.linalg.inv(cur.holders[s].T_object_tool) for s in carriers},
                            cur.T_world_object if not carriers else None,
                            tuple(fingers_free) + tuple(cur.holders), tuple(rests), self.params.rest_clearance,
                            self.support, self.contact.sink_allowance)

    def lift_direction(self, T_world_object: np.ndarray) -> np.ndarray:
        """The unit direction (3,) a resting object leaves its support along: the mean of the directions the fixtures
        push it at its touching set (the contact model's normals: +z on a flat table, the groove's bisector in a V);
        +z without a contact model or a touching set."""
        key = (T_world_object.tobytes(), self.contact)     # goals of one query may carry other contact settings
        if key not in self._normals:
            d = _UP
            if self.support is not None:
                normals = self.support.contact(T_world_object, self.contact, exact_depth=False).normals
                mean = normals.sum(axis=0) if len(normals) else np.zeros(3)
                if np.linalg.norm(mean) > 1e-9:
                    d = mean / np.linalg.norm(mean)
            self._normals[key] = d
        return self._normals[key]

    def _emit(self, cur: _Cursor, kind: str, arms, rows_full: np.ndarray, grid_step: float | None = None) -> None:
        """Time the polyline of full configurations ``rows_full`` and append it as a segment."""
        t, q = time_polyline(rows_full, self.v_max, self.a_max, grid_step or self.params.planner_step / 2,
                             self.params.limit_scale)
        holding = dict(cur.holders)
        cur.segments.append(Segment(kind, tuple(arms), holding, None if holding else cur.T_world_object, t, q))
        cur.q = q[-1].copy()

    def _fingers_move(self, cur: _Cursor, side: str, width: float, kind: str, where: str) -> None:
        """Open or close the ``side`` fingers to ``width`` with the arm still (the object stays put)."""
        idx = self.robot.finger_index[side]
        target = cur.q.copy()
        target[idx] = self._fingers(side, width)
        if np.allclose(target, cur.q, atol=1e-12, rtol=0):
            return
        check = self._check(cur, idx, fingers_free=(side,))
        rows = np.stack([cur.q, target])
        if not sweep_free(check, rows[:, idx], self.params.sweep_step / 10):
            raise MotionFailure(f"{kind} of the {side} hand, {where}", "the fingers collide while they move")
        self._emit(cur, kind, (side,), rows, grid_step=0.002)

    def _line(self, cur: _Cursor, side: str, displacement: np.ndarray, kind: str, where: str, carriers=(),
              fingers_free=(), rests=(), reverse_from: np.ndarray | None = None) -> np.ndarray:
        """Arm rows of a straight tool line; emitted from ``cur`` unless ``reverse_from`` (then returned, not emitted)."""
        q_from = cur.q if reverse_from is None else reverse_from
        idx = self.arm_index[side]
        try:
            arm_rows = tool_line(self.robot, side, q_from[idx], displacement, self.params.cartesian_step,
                                 self.params.max_joint_jump)
        except LineFailure as exc:
            raise MotionFailure(f"{kind} of the {side} arm, {where}", exc.why) from None
        if reverse_from is not None:
            return arm_rows
        rows = np.tile(cur.q, (len(arm_rows), 1))
        rows[:, idx] = arm_rows
        self._sweep_or_fail(cur, idx, rows, kind, side, where, carriers, fingers_free, rests)
        self._emit(cur, kind, (side,), rows, grid_step=self.params.sweep_step * 4)
        return arm_rows

    def _sweep_or_fail(self, cur, idx, rows, kind, side, where, carriers=(), fingers_free=(), rests=()) -> None:
        check = self._check(cur, idx, carriers, fingers_free, rests)
        dense = densify(rows[:, idx], self.params.sweep_step)
        hit = check.first_collision(dense)
        if hit is not None:
            pairs = check.colliding_pairs(dense[hit])
            raise MotionFailure(f"{kind} of the {side} arm, {where}", "the straight segment collides"
                                + (f" ({', '.join(pairs[:3])})" if pairs else " (the object sinks into its support)"))

    def _release(self, cur: _Cursor, side: str, home: bool, where: str) -> None:
        grip = cur.holders.pop(side)
        self._fingers_move(cur, side, self._open_width(side, grip.width), "release", where)
        self._retreat(cur, side, where)
        if home:
            idx = self.hand_index[side]
            self._transit(cur, idx, self.robot.q_home[idx], "transit", (side,), where)

    def _retreat(self, cur: _Cursor, side: str, where: str) -> None:
        """Back off the released object: along the approach axis, else the other approach directions, shorter."""
        gripper = self.robot.spec.arms[side].gripper
        R_world_tool = self.robot.tool_pose(side, cur.q[None])[0][:3, :3]
        d0 = self.params.approach_distance
        why = ""
        for distance in (d0, d0 / 2, d0 / 4, d0 / 6):
            for direction in _approach_directions(gripper.approach_axis, gripper.closing_axis):
                try:
                    self._line(cur, side, -distance * (R_world_tool @ direction), "retreat", where)
                    return
                except MotionFailure as exc:
                    why = exc.detail
        raise MotionFailure(f"retreat of the {side} arm, {where}", why)

    def _take(self, cur: _Cursor, side: str, after, where: str) -> None:
        """Transit to the pre-grasp, approach along the approach axis, close the fingers on the object."""
        grip = self._grips(after)[side]
        arm = self.arm_index[side]
        line, q_open = self._approach_line(cur, side, after, grip, where)
        idx = self.hand_index[side]
        target = q_open.copy()
        target[arm] = line[0]
        self._transit(cur, idx, target[idx], "transit", (side,), where)
        rows = np.tile(cur.q, (len(line), 1))
        rows[:, arm] = line
        self._emit(cur, "approach", (side,), rows, grid_step=self.params.sweep_step * 4)
        # at a handover the other hand holds the object while this one closes on it: the contract's `handover`
        self._fingers_move(cur, side, grip.width, "handover" if cur.holders else "grasp", where)
        cur.holders[side] = grip

    def _approach_line(self, cur: _Cursor, side: str, after, grip: Grip, where: str):
        """The approach's arm rows (pre-grasp first) and the grasp configuration with open fingers.

        The hand approaches along its approach axis by ``approach_distance`` with the fingers
        ``finger_margin`` wider than the jaw width. Where that pre-grasp or line collides (a
        hand close by at a handover, a tray wall, a leg of the part in the way), the narrower
        opening ``narrow_finger_margin``, then 25 other directions (the tool frame's axes, their
        diagonals, off the part's side first: see :func:`_approach_directions`), then half the
        distance, a quarter, a sixth, in that order.
        """
        arm, fingers = self.arm_index[side], self.robot.finger_index[side]
        gripper = self.robot.spec.arms[side].gripper
        d0, m0, narrow = self.params.approach_distance, self.params.finger_margin, self.params.narrow_finger_margin
        q_grasp = cur.q.copy()
        q_grasp[arm] = after.arms[side].q
        R_world_tool = self.robot.tool_pose(side, q_grasp[None])[0][:3, :3]
        directions = [R_world_tool @ d for d in _approach_directions(gripper.approach_axis, gripper.closing_axis)]
        why = ""
        for distance in (d0, d0 / 2, d0 / 4, d0 / 6):
            for k, direction in enumerate(directions):
                for margin in ((m0, narrow) if k == 0 else (narrow,)):
                    q_open = q_grasp.copy()
                    q_open[fingers] = self._fingers(side, min(grip.width + margin, gripper.max_width))
                    transit = self._check(cur, arm, q_base=q_open)          # the pre-grasp: no finger on the part
                    try:                                                   # the pre-grasp alone first: cheap
                        pre = tool_line(self.robot, side, q_open[arm], -distance * direction, distance,
                                        np.inf)[-1]
                    except LineFailure as exc:
                        why = exc.why
                        continue
                    if transit.first_collision(pre[None]) is not None:
                        why = f"every pre-grasp collides (last: {', '.join(transit.colliding_pairs(pre)[:3])})"
                        continue
                    try:
                        line = tool_line(self.robot, side, q_open[arm], -distance * direction,
                                         self.params.cartesian_step, self.params.max_joint_jump)[::-1]
                    except LineFailure as exc:
                        why = exc.why
                        continue
                    approach = self._check(cur, arm, q_base=q_open)     # open fingers clear of the part
                    if approach.first_collision(densify(line, self.params.sweep_step)) is not None:
                        why = "every approach line collides"
                        continue
                    return line, q_open
        raise MotionFailure(f"approach of the {side} arm, {where}", why)

    def _transit(self, cur: _Cursor, active: np.ndarray, goal: np.ndarray, kind: str, arms, where: str,
                 carriers=(), rests=(), time_limit: float | None = None, out_of_the_way: bool = True) -> None:
        """An OMPL path of the joints ``active`` to the values ``goal``; the idle arm may step aside if needed."""
        active = np.asarray(active)
        if np.allclose(cur.q[active], goal, atol=1e-12, rtol=0):
            return
        stage = f"{kind} of the {' and '.join(arms) or 'other'} joints, {where}"
        limit = self.params.edge_time_limit if time_limit is None else time_limit
        check = self._check(cur, active, carriers, rests=rests)
        self.queries += 1
        seed = self.seed * 100003 + self.queries
        try:
            path, used = plan_path(check, cur.q[active], goal, self.lower[active], self.upper[active], limit, seed,
                                   self.params.planner_step, self.params.sweep_step, stage, self.params.planner)
        except MotionFailure:
            idle = [s for s in SIDES if s not in arms and s not in cur.holders
                    and np.allclose(cur.q[self.arm_index[s]], self.robot.q_home[self.arm_index[s]])]
            if not (out_of_the_way and idle):
                raise
            extra = self.arm_index[idle[0]]
            both = np.concatenate([active, extra])
            check = self._check(cur, both, carriers, rests=rests)
            path, used = plan_path(check, cur.q[both], np.concatenate([goal, cur.q[extra]]), self.lower[both],
                             self.upper[both], limit, seed, self.params.planner_step, self.params.sweep_step,
                                   stage + f" (the {idle[0]} arm stepping aside)", self.params.planner)
            active = both
            arms = tuple(arms) + (idle[0],)
        self.ompl_queries += used
        rows = np.tile(cur.q, (len(path), 1))
        rows[:, active] = path
        self._emit(cur, kind, arms, rows)

    def _carry(self, cur: _Cursor, carry: list[str], before, after, where: str) -> None:
        """Lift (if resting), transfer, set down (if resting) with the arms of ``carry`` keeping their grasps."""
        q_after = self.configuration(after)
        if len(carry) == 2:
            self._carry_closed_chain(cur, before, after, q_after, where)
            return
        side = carry[0]
        arm = self.arm_index[side]
        if before.resting:
            lift = self.params.lift_distance * self.lift_direction(before.T_world_object)
            self._line(cur, side, lift, "lift", where, carriers=(side,), rests=(before.T_world_object,))
        top = q_after.copy()
        if after.resting:
            lower = self.params.lift_distance * self.lift_direction(after.T_world_object)
            top_arm = self._line(cur, side, lower, "place", where, reverse_from=q_after)
            top[arm] = top_arm[-1]
        self._transit(cur, arm, top[arm], "transfer", (side,), where, carriers=(side,))
        if after.resting:
            rows = np.tile(cur.q, (len(top_arm), 1))
            rows[:, arm] = top_arm[::-1]
            self._sweep_or_fail(cur, arm, rows, "place", side, where, carriers=(side,),
                                rests=(after.T_world_object,))
            self._emit(cur, "place", (side,), rows, grid_step=self.params.sweep_step * 4)

    def _carry_closed_chain(self, cur: _Cursor, before, after, q_after: np.ndarray, where: str) -> None:
        """Both arms carry: the object's path (lift, transfer, set-down), both arms solved along it.

        The object's poses along the path are solved for each arm (seeded by the previous
        solution), so both tools keep their grasps at every row; between rows the hands
        drift apart by at most ``closed_chain_drift`` (checked densely, else the stage fails).
        The lift is solved from the arms' joints now, the set-down backwards from the place
        posture (as a one-arm set-down is), and the transfer from the top of the lift must
        arrive at the top of the set-down on its IK branch (the arms are redundant: solved
        forwards they may reach the place another way); it is the straight line between the
        lifted poses when that is valid, else a path OMPL plans for the object
        (:meth:`_object_path`).
        """
        step = self.params.cartesian_step
        T_a, T_b = before.T_world_object, after.T_world_object
        T_a_up, T_b_up = T_a.copy(), T_b.copy()
        if before.resting:
            T_a_up[:3, 3] += self.params.lift_distance * self.lift_direction(T_a)
        if after.resting:
            T_b_up[:3, 3] += self.params.lift_distance * self.lift_direction(T_b)
        place, q_top = None, q_after
        if after.resting:
            place = self._chain_rows(cur, interpolate_poses(T_b, T_b_up, step), q_after, f"two-handed place, {where}")[::-1]
            q_top = place[0]
        if before.resting:
            lift = self._chain_rows(cur, interpolate_poses(T_a, T_a_up, step), cur.q, f"two-handed lift, {where}")
            self._carry_leg(cur, "lift", lift, (T_a,), where)
        stage = f"two-handed transfer, {where}"
        try:
            rows = self._chain_rows(cur, interpolate_poses(T_a_up, T_b_up, step), cur.q, stage, q_to=q_top)
            self._carry_leg(cur, "transfer", rows, (), where, arrive=q_top)
        except MotionFailure as exc:
            rows = self._object_path(cur, T_a_up, T_b_up, q_top, stage, exc.reason)
            self._carry_leg(cur, "transfer", rows, (), where, arrive=q_top)
        if place is not None:
            self._carry_leg(cur, "place", place, (T_b,), where)

    def _chain_rows(self, cur: _Cursor, T_object: np.ndarray, q_from: np.ndarray, stage: str,
                    q_to: np.ndarray | None = None) -> np.ndarray:
        """Full configurations ``(K, nq)`` holding the object at the poses ``T_object`` (K, 4, 4) in both hands' grasps, each
        arm solved from ``q_from`` (nq, row 0) pose by pose, drifting towards ``q_to`` (nq) at the last pose when given
        (:func:`~.cartesian.solve_along`); :class:`MotionFailure` naming ``stage`` where an arm cannot."""
        rows = np.tile(q_from, (len(T_object), 1))
        for s in SIDES:
            idx = self.arm_index[s]
            try:
                rows[:, idx] = solve_along(self.robot, s, T_object @ cur.holders[s].T_object_tool, q_from[idx],
                                           self.params.max_joint_jump, None if q_to is None else q_to[idx])
            except LineFailure as exc:
                raise MotionFailure(stage, exc.why) from None
        return rows

    def _carry_leg(self, cur: _Cursor, kind: str, rows: np.ndarray, rests, where: str,
                   arrive: np.ndarray | None = None) -> None:
        """The two-handed rows ``rows`` (K, nq) from the arms' joints now, checked (the hands' drift, the dense sweep) and
        emitted as one segment; ``arrive`` (nq,): the posture they must end at, within ``max_joint_jump``."""
        both = np.concatenate([self.arm_index[s] for s in SIDES])
        stage = f"two-handed {kind}, {where}"
        if arrive is not None:
            gap = np.abs(rows[-1] - arrive).max()
            if gap > self.params.max_joint_jump:
                raise MotionFailure(stage, f"the arms arrive {gap:.2f} rad from the posture they go on from (another "
                                           "IK branch)")
            rows = np.vstack([rows[:-1], arrive[None]])
        drift = self._drift(rows, cur.holders)
        if drift > self.params.closed_chain_drift:
            raise MotionFailure(stage, f"the hands disagree on the object by {drift * 1000:.2f} mm")
        self._sweep_or_fail(cur, both, rows, kind, "right and left", where, carriers=SIDES, rests=rests)
        self._emit(cur, kind, SIDES, rows, grid_step=self.params.sweep_step * 4)

    def _object_path(self, cur: _Cursor, T_a: np.ndarray, T_b: np.ndarray, q_end: np.ndarray, stage: str,
                     straight: str) -> np.ndarray:
        """Full configurations ``(K, nq)`` carrying the object in both hands from ``T_a`` to ``T_b`` around what the
        straight line meets (``straight``: why it failed); ``q_end`` (nq,) is the arms' posture at ``T_b``.

        OMPL plans over the object's position and the share ``u`` of its turn from ``T_a``'s
        rotation to ``T_b``'s (the rotation stays on that slerp) in a box around both poses
        (``object_path_margin`` wider, up to ``object_path_rise`` higher). A state is valid when
        both arms reach its pose by IK (from their joints now or at the end) and the robot
        holding the object there collides with nothing. A motion from a state the search has
        reached is valid when both arms follow it on one IK branch (its poses every
        ``object_path_step`` m solved from the posture the state was reached with, no joint
        jumping more than ``max_joint_jump`` between them), the joint rows swept every
        ``sweep_step`` collide with nothing, and it arrives where the search reached the other
        state if it did: so every edge of OMPL's trees, and the path, keeps both arms on one
        branch. The rows are those of the checked motions along the path.
        """
        both = np.concatenate([self.arm_index[s] for s in SIDES])
        check = self._check(cur, both, carriers=SIDES)
        params = IKParams(restarts=0)
        R_a, R_b = T_a[:3, :3], T_b[:3, :3]
        jump = self.params.max_joint_jump

        def poses(x: np.ndarray) -> np.ndarray:
            T = slerp_poses(R_a, R_b, x[:, 3])
            T[:, :3, 3] = x[:, :3]
            return T

        def solve(x: np.ndarray, seed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Full configurations (N, nq) at the states ``x`` (N, 4), both arms' IK from ``seed`` (nq,); which reach."""
            T_object = poses(x)
            q = np.tile(cur.q, (len(x), 1))
            ok = np.ones(len(x), bool)
            for s in SIDES:
                r = solve_ik(self.robot.arms[s].chain, T_object @ cur.holders[s].T_object_tool, params,
                             q_first=np.tile(seed[self.arm_index[s]], (len(x), 1)))
                q[:, self.arm_index[s]] = r.q
                ok &= r.ok
            return q, ok

        def valid(x: np.ndarray) -> bool:
            for seed in (cur.q, q_end):             # from the arms' joints now, or from those they end at
                q, ok = solve(x[None], seed)
                if ok[0] and not check.collides(q[:, both])[0]:
                    return True
            return False

        reached: dict[tuple, np.ndarray] = {}      # state -> the posture (nq,) the search reached it with
        checked: dict[tuple, np.ndarray] = {}      # (state a, state b) -> the rows (n, nq) of a valid motion a -> b

        def along(a: np.ndarray, b: np.ndarray, q_a: np.ndarray) -> np.ndarray | None:
            """Full configurations (n, nq) at the poses every ``object_path_step`` after ``a`` up to ``b``, all solved
            from ``q_a`` (a's posture); None unless both arms reach every pose on one branch."""
            n = max(1, int(np.ceil(np.linalg.norm(b[:3] - a[:3]) / self.params.object_path_step)))
            q, ok = solve(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a), q_a)
            if not ok.all() or np.abs(np.diff(np.vstack([q_a, q]), axis=0)).max() > jump:
                return None
            return q

        def motion_valid(a: np.ndarray, b: np.ndarray) -> bool:
            q_a = reached.get(tuple(a))
            if q_a is None:         # a state the simplifier interpolated: not reached by a checked motion
                return False
            q = along(a, b, q_a)
            if q is None or check.collides(densify(np.vstack([q_a, q])[:, both], self.params.sweep_step)[1:]).any():
                return False
            known = reached.get(tuple(b))
            if known is not None and np.abs(q[-1] - known).max() > jump:
                return False        # the other tree's state: arrive on its branch
            reached.setdefault(tuple(b), q[-1])
            checked[(tuple(a), tuple(b))] = q
            return True

        p_a, p_b = T_a[:3, 3], T_b[:3, 3]
        margin = self.params.object_path_margin
        lo = np.append(np.minimum(p_a, p_b) - margin, 0.0)
        hi = np.append(np.maximum(p_a, p_b) + margin, 1.0)
        lo[2], hi[2] = min(p_a[2], p_b[2]), max(p_a[2], p_b[2]) + self.params.object_path_rise
        x_a, x_b = np.append(p_a, 0.0), np.append(p_b, 1.0)
        if check.collides(q_end[None, both])[0]:
            raise MotionFailure(stage, f"the straight line fails ({straight}) and the arms' posture where it ends collides")
        reached[tuple(x_a)], reached[tuple(x_b)] = cur.q.copy(), q_end.copy()
        self.queries += 1
        try:
            x = solve_box(valid, motion_valid, x_a, x_b, lo, hi, self.params.object_path_time_limit,
                          self.seed * 100003 + self.queries, stage, self.params.planner)
        except MotionFailure as exc:
            raise MotionFailure(stage, f"the straight line fails ({straight}) and {exc.reason}") from None
        self.ompl_queries += 1
        rows = [cur.q[None]]
        for a, b in zip(map(tuple, x[:-1]), map(tuple, x[1:])):     # each edge as it was checked (the goal's tree
            if (a, b) in checked:                                    # checked its edges from b to a)
                rows.append(checked[(a, b)])
            else:
                rows.append(np.vstack([checked[(b, a)][-2::-1], reached[b][None]]))
        return np.vstack(rows)

    def _drift(self, q_rows: np.ndarray, holders: Mapping[str, Grip]) -> float:
        """Largest disagreement (m) of the two hands on the object along the rows, sampled densely.

        The translation of the object's origin, plus its rotation's angle times 0.1 m (a point
        10 cm from the origin).
        """
        dense = densify(q_rows, self.params.sweep_step)
        T = [self.robot.tool_pose(s, dense) @ np.linalg.inv(holders[s].T_object_tool) for s in SIDES]
        dp = np.linalg.norm(T[0][:, :3, 3] - T[1][:, :3, 3], axis=1)
        R = np.einsum("nji,njk->nik", T[0][:, :3, :3], T[1][:, :3, :3])
        angle = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1))
        return float(np.max(dp + 0.1 * angle))

    def _close(self, cur: _Cursor, q_target: np.ndarray, where: str) -> EdgeMotion:
        if cur.segments and not np.allclose(cur.q, q_target, atol=1e-9, rtol=0):
            raise RuntimeError(f"motion {where} ends {np.abs(cur.q - q_target).max():.3g} away from its key posture")
        if cur.segments:
            last = cur.segments[-1]
            q = last.q.copy()
            q[-1] = q_target
            cur.segments[-1] = Segment(last.kind, last.arms, last.holding, last.T_world_object, last.t, q)
        return EdgeMotion(tuple(cur.segments))



"""A*'s lower bounds: what a plan still needs from a node, in seconds (docs/graph.md, "Search").

Every bound is admissible for the motion layer's planned durations (it never exceeds what
any completion of the plan takes: :mod:`.costs` bounds each motion, and ``travel`` obeys the
triangle inequality) and consistent along the edges. The ``h_*`` methods are what the edge
kinds read (:class:`~.edges.BoundView`); the others are their parts, cached per query, and
those that depend on the database and the robot only are kept across the queries of a
session (``PostureSearch.cache``). Arrays ``(K,)`` run over grasps (indices into a hand's
grasp set) or rows of a table; joint values ``(K, 7)`` rad.
"""

from __future__ import annotations

import numpy as np

from ...io.robotfile import SIDES
from .states import AirPose, Holding, ObjectState, OneHand, TableRest
from .strategy import CHANGES, HANDOVER, JOIN, Strategy
from .tables import Tables, find


class Bounds:
    """The lower bounds of one query's graph on ``tables`` under ``strategy``.

    ``heavy``: the object is over one arm's payload (two-handed holds only); ``sequential``:
    the arms move one after the other for the rest of any plan (no two-handed carry can come).
    """

    def __init__(self, tables: Tables, strategy: Strategy, heavy: bool, sequential: bool):
        self.tables = tables
        self.strategy = strategy
        self.heavy = heavy
        self.sequential = sequential
        self.costs = tables.costs
        self.dp = tables.dp
        self.cache = tables.postures.cache
        self._handover_bound: dict[str, np.ndarray] = {}
        self._goal_ends: dict[str, tuple[float, float, float]] = {}
        self._h_change: dict[tuple[str, ObjectState | None, int], np.ndarray] = {}
        self._h_rows: dict[tuple[str, ObjectState | None, bool], tuple[np.ndarray, np.ndarray]] = {}
        self._put_down: dict[tuple[str, bool], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._after: dict[tuple[str, int], np.ndarray] = {}
        self._onward: dict[tuple[str, TableRest, bool], np.ndarray] = {}

    # -- at the poses of DP ------------------------------------------------------------------

    def handover_bound(self, side: str) -> np.ndarray:
        """``(M,)`` s: per pose of DP, the least time for ``side`` to take the object there and carry it straight to
        the goal and let go (the hand-pair table left out: a lower bound of every handover to ``side`` there)."""
        if side not in self._handover_bound:
            reach, goal = self.dp.reach[side], self.tables.reach(side, self.tables.goal)
            bound = np.full(len(reach.indptr) - 1, np.inf)
            if len(goal.grasp) and len(reach.grasp):
                k, found = find(goal.grasp, reach.grasp)
                hit = np.flatnonzero(found)
                kk, g = k[hit], reach.grasp[hit]
                q_g = goal.q[kk]
                t = self.tables.dp_hand(side)[hit] + self.costs.travel(side, reach.q[hit], q_g) \
                    + self.costs.release(side, q_g, g)
                np.minimum.at(bound, self.tables.dp_rows(side)[2][hit], t)
            self._handover_bound[side] = bound
        return self._handover_bound[side]

    def air_bound(self, side: str) -> np.ndarray:
        """``(M,)`` s: a lower bound of the time ``side`` needs to take the object at each pose of DP."""
        key = ("air_bound", side, self.costs.motion)
        if key not in self.cache:
            bound = np.full(len(self.dp.reach[side].indptr) - 1, np.inf)
            np.minimum.at(bound, self.tables.dp_rows(side)[2], self.tables.dp_hand(side))
            self.cache[key] = bound
        return self.cache[key]

    def after_handover(self, side: str, poses: np.ndarray, progress: int) -> np.ndarray:
        """``(len(poses),)`` s: a lower bound, per pose of DP, of a plan's rest after ``side`` took the object there from
        the other hand (that hand's release not included; the change made is number ``progress``) when another
        grasp change follows: ``side``'s least take there plus :meth:`h_change` of that grasp. Computed for all
        of DP's poses at once, on first need."""
        key = (side, progress)
        if key not in self._after:
            t = self.tables.dp_hand(side) + self._h_change_of(side, None, min(self.strategy.max_changes - progress, 2))
            after = np.full(len(self.dp.reach[side].indptr) - 1, np.inf)
            np.minimum.at(after, self.tables.dp_rows(side)[2], t)
            self._after[key] = after
        return self._after[key][poses]

    def h_air(self, H: Holding, poses: np.ndarray, q_there: np.ndarray, release: np.ndarray,
              progress: int) -> np.ndarray:
        """``(P,)`` s: lower bounds after carrying the object held as ``H`` to the poses ``poses`` of DP (``q_there``
        ``(P, 7)`` and ``release`` ``(P,)``: the holding arm's posture there and its least release, as
        :meth:`~.tables.Tables.carry_to_air` gives them), where a grasp change follows."""
        if not isinstance(H, OneHand):
            return np.full(len(poses), self.h_two())
        # the other hand takes it there; then this one lets go (a handover) or both carry on (a join)
        b, strategy, p = H.other, self.strategy, progress
        h = np.full(len(poses), np.inf)
        if strategy.allows(p, HANDOVER):
            # the taker carries it straight to the goal only if the plan may end after this change
            over = self.handover_bound(b)[poses] if strategy.done(p + 1) else np.full(len(poses), np.inf)
            if strategy.may_change(p + 1, CHANGES):
                over = np.minimum(over, self.after_handover(b, poses, p + 1))
            h = release + over
        if strategy.allows(p, JOIN):
            join = self.air_bound(b)[poses] + self.h_two()
            if strategy.joins_only(p):
                # both carry on to the goal (as :meth:`h_one` bounds it before): this hand's carry from the pose
                # with its grasp, the other's take there and release at the goal (consistent with that bound:
                # travel obeys the triangle inequality)
                q_goal = self.tables.q(H.side, H.grasp, self.tables.goal)
                carry = np.full(len(poses), np.inf) if q_goal is None else (
                    self.costs.travel(H.side, q_there, q_goal) + self.costs.release(H.side, q_goal, H.grasp))
                join = np.maximum(join, self.air_bound(b)[poses] + carry + self.goal_ends(b)[0])
            h = np.minimum(h, join)
        return h

    # -- one hand --------------------------------------------------------------------------

    def goal_ends(self, side: str) -> tuple[float, float, float]:
        """For ``side`` at the goal, over its surviving grasps there: the least release (open, home), the least time
        from home to the grasp, and the least of both together (s); inf where no grasp of ``side`` survives."""
        if side not in self._goal_ends:
            g = self.tables.reach(side, self.tables.goal)
            if not len(g.grasp):
                self._goal_ends[side] = (np.inf, np.inf, np.inf)
            else:
                home, release = self.costs.from_home(side, g.q), self.costs.release(side, g.q, g.grasp)
                self._goal_ends[side] = (float(release.min()), float(home.min()), float((home + release).min()))
        return self._goal_ends[side]

    def h_rest(self) -> float:
        """A lower bound of what every unfinished plan still needs: a hand letting go at the goal."""
        return min(self.goal_ends(s)[0] for s in SIDES)

    def direct(self, side: str, state: ObjectState, rows: np.ndarray) -> np.ndarray:
        """``(K,)`` s: carrying with ``side``'s surviving grasps ``rows`` (indices into ``reach``) from ``state``
        straight to the goal and letting go there; inf where the grasp does not survive at the goal."""
        s, goal = self.tables.reach(side, state), self.tables.reach(side, self.tables.goal)
        out = np.full(len(rows), np.inf)
        if not len(rows) or not len(goal.grasp):
            return out
        grasp = s.grasp[rows]
        k, hit = find(goal.grasp, grasp)
        q_a, q_b = s.q[rows[hit]], goal.q[k[hit]]
        out[hit] = self.costs.travel(side, q_a, q_b) + self.costs.release(side, q_b, grasp[hit])
        return out

    def h_one(self, side: str, state: ObjectState, rows: np.ndarray, progress: int) -> np.ndarray:
        """Lower bounds (s) for one-hand holds ready to carry: the direct finish, or :meth:`h_change`."""
        out = self.direct(side, state, rows) if self.strategy.done(progress) else np.full(len(rows), np.inf)
        if self.strategy.joins_only(progress):
            # the other hand joins and both carry on: this hand keeps its grasp to the goal (its own moves there add
            # up to at least the direct carry), the other closes on the object and both let go
            other = self.goal_ends(SIDES[1 - SIDES.index(side)])[0]
            out = np.minimum(out, self.direct(side, state, rows) + self.costs.least_fingers() + other)
        elif self.strategy.may_change(progress, CHANGES):
            out = np.minimum(out, self.h_change(side, state, progress)[rows])
        return out

    def h_change(self, side: str, state: ObjectState, progress: int) -> np.ndarray:
        """``(K,)`` s, per surviving grasp of ``side`` at ``state``: a lower bound of every rest of a plan, from ``side``
        holding the object there after ``progress`` changes, that changes grasps again (docs/graph.md, "Search").

        Either the other hand ends at the goal: ``side`` opens and goes home, the other closes, comes from home to
        the goal and lets go (the two arms' times add up unless a two-handed carry may come, where they may
        overlap). Or ``side`` ends there: when arms move one at a time it changes its own grasp only at a put-down
        (from here to a table placement with this grasp, open and close, from there to a goal grasp) or by giving
        the object away and taking it back (two changes: home on the way); otherwise (a second hand may join and
        carry along) from here to a goal grasp with at least one finger move.

        At a pose of DP the bound is a slice of one array over DP's whole table of ``side``, computed on first
        need: the search asks it at hundreds of DP's poses a query."""
        more = min(self.strategy.max_changes - progress, 2)
        if isinstance(state, AirPose):
            indptr = self.dp.reach[side].indptr
            return self._h_change_of(side, None, more)[indptr[state.index]:indptr[state.index + 1]]
        return self._h_change_of(side, state, more)

    def _h_change_of(self, side: str, state: ObjectState | None, more: int) -> np.ndarray:
        """:meth:`h_change` at ``state`` (None: every row of DP's table) with at most ``more`` (1, 2) changes left."""
        key = (side, state, more)
        if key not in self._h_change:
            gone, same = self._h_parts(side, state, last=more == 1)
            f = self.costs.least_fingers()
            release_b, home_b, both_b = self.goal_ends(SIDES[1 - SIDES.index(side)])
            if self.sequential:
                other_end = gone + both_b
                if more >= 2:
                    same = np.minimum(same, 4 * f + gone + self.goal_ends(side)[2])
            else:
                other_end = np.maximum(gone, home_b) + release_b
            self._h_change[key] = np.minimum(same, 2 * f + other_end)
        return self._h_change[key]

    def _h_parts(self, side: str, state: ObjectState | None, last: bool) -> tuple[np.ndarray, np.ndarray]:
        """What :meth:`h_change` needs per surviving grasp of ``side`` at ``state`` (None: DP's table): the time from its
        posture to home, and the bound of ``side`` changing its own grasp once and ending at the goal (``last``: that
        change is the plan's last, so the new grasp is carried straight to the goal)."""
        key = (side, state, last)
        if key not in self._h_rows:
            if state is None:
                reach = self.dp.reach[side]
                q, grasp = reach.q, reach.grasp
                gone = self.tables.dp_home(side)
            else:
                s = self.tables.reach(side, state)
                q, grasp = s.q, s.grasp
                gone = self.costs.from_home(side, q) if len(q) else np.zeros(0)
            f = self.costs.least_fingers()
            same = self.via_table(side, q, grasp, last) + 2 * f if self.sequential else f + self.to_goal(side, q)
            self._h_rows[key] = (gone, same)
        return self._h_rows[key]

    def to_goal(self, side: str, q: np.ndarray) -> np.ndarray:
        """``(K,)`` s: from each posture ``q`` ``(K, 7)`` of ``side`` to its nearest goal grasp and let go there (the
        fingers' close left out); inf where no grasp of ``side`` survives at the goal. In blocks of rows: the
        pairs (K, G) of a whole DP table would not fit in memory."""
        goal = self.tables.reach(side, self.tables.goal)
        out = np.full(len(q), np.inf)
        if not len(goal.grasp):
            return out
        release = self.costs.release(side, goal.q, goal.grasp)[None]
        block = max(1, 2 ** 18 // len(goal.grasp))
        for lo in range(0, len(q), block):
            rows = q[lo:lo + block]
            out[lo:lo + len(rows)] = np.min(self.costs.travel(side, rows[:, None], goal.q[None]) + release, axis=1)
        return out

    # -- through a put-down ---------------------------------------------------------------------

    def via_table(self, side: str, q: np.ndarray, grasp: np.ndarray, last: bool = False) -> np.ndarray:
        """``(K,)`` s, for ``side`` holding with grasps ``grasp`` ``(K,)`` at postures ``q`` ``(K, 7)``: the least time to
        carry the object with that grasp to a put-down placement where it survives, then (with another grasp there,
        the fingers left out) on to a goal grasp of ``side`` (``last``: that same grasp) and let go; inf where none.
        Computes the put-down placements. All (row, placement) pairs at once, from :meth:`put_down_rows`."""
        out = np.full(len(grasp), np.inf)
        t_grasp, t_q, t_onward = self.put_down_rows(side, last)
        if not len(t_grasp) or not len(grasp):
            return out
        lo, hi = np.searchsorted(t_grasp, grasp, "left"), np.searchsorted(t_grasp, grasp, "right")
        n = hi - lo
        src = np.repeat(np.arange(len(grasp)), n)
        dst = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n) + np.repeat(lo, n)
        np.minimum.at(out, src, self.costs.travel(side, q[src], t_q[dst]) + t_onward[dst])
        return out

    def put_down_rows(self, side: str, last: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The surviving grasps of ``side`` at every put-down placement, sorted by grasp: grasp ``(R,)``, posture
        ``(R, 7)``, and per row :meth:`regrasp_onward` (``last``: the regrasp there is the plan's last change). Empty
        where no goal grasp survives."""
        key = (side, last)
        if key not in self._put_down:
            reach = self.tables.reach
            there = [p for p in self.tables.placements() if len(reach(side, p).grasp)] \
                if len(reach(side, self.tables.goal).grasp) else []
            grasp = np.concatenate([reach(side, p).grasp for p in there] + [np.zeros(0, np.int64)])
            q = np.concatenate([reach(side, p).q for p in there] + [np.zeros((0, self.dp.reach[side].q.shape[1]))])
            onward = np.concatenate([self.regrasp_onward(side, p, last) for p in there] + [np.zeros(0)])
            order = np.argsort(grasp, kind="stable")
            self._put_down[key] = (grasp[order], q[order], onward[order])
        return self._put_down[key]

    def regrasp_onward(self, side: str, p: TableRest, last: bool) -> np.ndarray:
        """``(R,)`` s, per surviving grasp of ``side`` at put-down placement ``p``: the least time to move to the posture
        of another grasp there (the same hand changes its grasp, the fingers left out) and from it on to a goal grasp
        and let go (:meth:`to_goal`; ``last``: no change follows, so that grasp carried straight to the goal,
        :meth:`direct`); inf where there is none. ``travel`` obeys the triangle inequality, so whatever follows the
        regrasp (more put-downs) takes at least this."""
        key = (side, p, last)
        if key not in self._onward:
            s = self.tables.reach(side, p)
            onward = self.direct(side, p, np.arange(len(s.grasp))) if last else self.to_goal(side, s.q)
            pairs = self.costs.travel(side, s.q[:, None], s.q[None]) + onward[None]
            np.fill_diagonal(pairs, np.inf)
            self._onward[key] = pairs.min(axis=1) if len(s.grasp) else np.zeros(0)
        return self._onward[key]

    def h_table(self, H: Holding, state: ObjectState, progress: int, arrived: bool = False) -> float:
        """Lower bound (s) at a put-down (``arrived`` there), or before going to one, held as ``H`` at ``state``: a grasp
        change follows."""
        if isinstance(H, OneHand):
            row = self.tables.row(H.side, H.grasp, state)
            if self.strategy.joins_only(progress):     # the other hand joins at the rest: as :meth:`h_one` bounds it
                return float(self.h_one(H.side, state, np.array([row]), progress)[0])
            return float(self.h_change(H.side, state, progress)[row])
        return float(self.pair_change(state, np.array([H.right]), np.array([H.left]), progress, arrived)[0])

    # -- two hands -----------------------------------------------------------------------------

    def h_two(self) -> float:
        """Lower bound (s) for two-hand holds: both hands let go, one of them at the goal (for an object one arm
        cannot carry, both there, or a put-down first: both open and close again)."""
        return self.both_finish() if self.heavy else self.costs.least_fingers() + self.h_rest()

    def h_two_change(self) -> float:
        """Lower bound (s) for two-hand holds before a grasp change: for an object one arm cannot carry, the change
        is a put-down with both (two hands open and close again) and both let go at the goal."""
        return 4 * self.costs.least_fingers() + self.both_finish() if self.heavy else self.h_two()

    def h_both_change(self, state: ObjectState, i: np.ndarray, j: np.ndarray, progress: int,
                      arrived: bool = False) -> np.ndarray:
        """For an object one arm cannot carry: ``(K,)`` s, lower bounds of the rest of a plan from the two-hand holds
        ``(i[k], j[k])`` at ``state`` whose next grasp change is a put-down with both hands (the only change such an
        object has): at ``state`` itself when it has just ``arrived`` at that put-down, else at another, after a
        two-handed carry there (the slower arm's move). At the put-down both hands open, move to other grasps and
        close (four finger moves), then carry on to the goal and let go: at least each hand's own move to another
        grasp there and on to the goal with its release (:meth:`regrasp_onward`; the arms move one after the other
        there), the slower of the two plus the other's least release at the goal."""
        last = self.strategy.max_changes - progress == 1
        out = np.full(len(i), np.inf)
        for p in [state] if arrived else [p for p in self.tables.placements(two_hands=True) if p is not state]:
            carry, onward, ok = np.zeros(len(i)), {}, np.ones(len(i), bool)
            for side, grasps, other in (("right", i, "left"), ("left", j, "right")):
                there = self.tables.reach(side, p)
                if not len(there.grasp):
                    ok[:] = False
                    break
                k, found = find(there.grasp, grasps)
                ok &= found
                onward[side] = self.regrasp_onward(side, p, last)[k] + self.goal_ends(other)[0]
                if not arrived:
                    here = self.tables.reach(side, state)
                    carry = np.maximum(carry, self.costs.travel(side, here.q[np.searchsorted(here.grasp, grasps)],
                                                                there.q[k]))
            if ok.any():
                bound = carry + 4 * self.costs.least_fingers() + np.maximum(onward["right"], onward["left"])
                out = np.minimum(out, np.where(ok, bound, np.inf))
        return out

    def pair_change(self, state: ObjectState, i: np.ndarray, j: np.ndarray, progress: int,
                    arrived: bool = False) -> np.ndarray:
        """``(K,)`` s: lower bounds for the two-hand holds ``(i[k], j[k])`` at ``state`` when a grasp change comes next:
        :meth:`h_both_change` for an object one arm cannot carry, else :meth:`h_two_change`."""
        if self.heavy:
            return self.h_both_change(state, i, j, progress, arrived)
        return np.full(len(i), self.h_two_change())

    def both_finish(self) -> float:
        """The least time (s) for both hands to let go at the goal."""
        return sum(self.goal_ends(s)[0] for s in SIDES)

    def h_pair(self, state: ObjectState, i: np.ndarray, j: np.ndarray, progress: int) -> np.ndarray:
        """Lower bounds (s) for the two-hand holds ``(i[k], j[k])`` ready to carry at ``state``: the direct finish
        (both carry to the goal and let go), or :meth:`h_two`'s bound when more changes are allowed."""
        out = np.full(len(i), np.inf)
        if self.strategy.done(progress):
            t, release = np.zeros(len(i)), np.zeros(len(i))
            ok = np.ones(len(i), bool)
            for side, grasps in (("right", i), ("left", j)):
                s, goal = self.tables.reach(side, state), self.tables.reach(side, self.tables.goal)
                if not len(goal.grasp):
                    return self.pair_change(state, i, j, progress) if self.strategy.may_change(progress, CHANGES) \
                        else out
                ks = np.searchsorted(s.grasp, grasps)
                kg, found = find(goal.grasp, grasps)
                ok &= found
                t = np.maximum(t, self.costs.travel(side, s.q[ks], goal.q[kg]))
                release = release + self.costs.release(side, goal.q[kg], grasps)
            out = np.where(ok, t + release, np.inf)
        if self.strategy.may_change(progress, CHANGES):
            out = np.minimum(out, self.pair_change(state, i, j, progress))
        return out

    def h_join(self, H: OneHand, state: ObjectState, grasps: np.ndarray, progress: int) -> np.ndarray:
        """Lower bounds (s) for the two-hand holds at ``state`` made by the other hand joining ``H`` with ``grasps``
        ``(K,)`` (change number ``progress``) when both carry on: :meth:`h_pair` of those pairs."""
        mine = np.full(len(grasps), H.grasp)
        i, j = (mine, grasps) if H.side == "right" else (grasps, mine)
        return self.h_pair(state, i, j, progress)

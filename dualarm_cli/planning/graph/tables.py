"""The tables the search reads: which grasps reach where, and what each move costs.

For one query (:class:`~.postures.Postures`): ``reach`` (the grasps of a hand with a
collision-free IK solution at an object state, computed on first need), ``take`` and
``release`` (a hand coming from home to a grasp and closing, opening and going home),
``regrasp`` (the same hand from one grasp to another), ``carry`` (the holding arms from one
state to another), ``pairs`` (right/left grasp pairs of DP's hand-pair table with both
hands reaching) and the put-down ``placements`` (:mod:`.table_placements`). Times are the
lower bounds of :mod:`.costs`, in seconds; joint values ``(7,)`` rad; grasps are indices
into a hand's grasp set.
"""

from __future__ import annotations

import time

import numpy as np

from ...io.robotfile import SIDES
from ...params import GraphParams
from .costs import DurationModel
from .postures import ArmPosture, Postures, Survivors
from .states import AirPose, Holding, ObjectState, OneHand, TableRest, TwoHands
from .table_placements import table_placements


def find(sorted_grasp: np.ndarray, grasp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each of ``grasp`` (K,) sits in the ascending, non-empty ``sorted_grasp`` (indices clipped into it) and
    whether it is there: ``(k, found)``."""
    k = np.minimum(np.searchsorted(sorted_grasp, grasp), len(sorted_grasp) - 1)
    return k, sorted_grasp[k] == grasp


class Tables:
    """The reach and cost tables of one query on ``postures``; ``seed`` draws the put-down placements."""

    def __init__(self, postures: Postures, costs: DurationModel, params: GraphParams, seed: int):
        self.postures = postures
        self.start, self.goal = postures.start, postures.goal
        self.costs = costs
        self.params = params
        self.seed = seed
        self.dp = postures.dp
        self._reach: dict[tuple[str, ObjectState], Survivors] = {}
        self._air: dict[int, AirPose] = {}
        self._placements: tuple[TableRest, ...] | None = None
        self._free: np.ndarray | None = None
        self._pairs: dict[ObjectState, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def reach(self, side: str, state: ObjectState) -> Survivors:
        """The grasps of ``side`` with a collision-free IK solution with the object at ``state`` (cached)."""
        key = (side, state)
        if key not in self._reach:
            self._reach[key] = state.survivors(side, self.postures)
        return self._reach[key]

    def q(self, side: str, grasp: int, state: ObjectState) -> np.ndarray | None:
        """The joint values (7,) of ``side`` holding with ``grasp`` at ``state``, None where that grasp does not survive."""
        k = self.row(side, grasp, state)
        return None if k is None else self.reach(side, state).q[k]

    def row(self, side: str, grasp: int, state: ObjectState) -> int | None:
        """The index of ``grasp`` among the survivors of ``side`` at ``state`` (:meth:`reach`), None where it is not one."""
        s = self.reach(side, state)
        k = int(np.searchsorted(s.grasp, grasp))
        return k if k < len(s.grasp) and s.grasp[k] == grasp else None

    def arm_postures(self, H: Holding, state: ObjectState) -> dict[str, ArmPosture]:
        """The holding arms of ``H`` with the object at ``state``."""
        return {side: ArmPosture(g, self.q(side, g, state)) for side, g in H.arms().items()}

    def take(self, side: str, state: ObjectState) -> np.ndarray:
        """Times (s) for ``side`` to take the object at ``state`` with each surviving grasp."""
        s = self.reach(side, state)
        return self.costs.take(side, s.q, s.grasp)

    def release(self, side: str, state: ObjectState, grasp: int) -> float:
        """Time (s) for ``side`` holding with ``grasp`` at ``state`` to let go and go home."""
        return float(self.costs.release(side, self.q(side, grasp, state), grasp))

    def regrasp(self, side: str, state: ObjectState, grasp: int, rows: np.ndarray) -> np.ndarray:
        """Times (s) for ``side`` holding with ``grasp`` at ``state`` to let go and take it again with its surviving
        grasps ``rows`` there (indices into :meth:`reach`), without going home."""
        s = self.reach(side, state)
        return self.costs.regrasp(side, self.q(side, grasp, state), grasp, s.q[rows], s.grasp[rows])

    def release_all(self, H: Holding, state: ObjectState) -> float:
        """Time (s) for every hand of ``H`` to let go at ``state``, one after the other."""
        return sum(self.release(side, state, g) for side, g in H.arms().items())

    def carry(self, H: Holding, a: ObjectState, b: ObjectState) -> float | None:
        """Time (s) to carry the object held as ``H`` from ``a`` to ``b`` (lift, move, lower); None if ``b`` is out of reach."""
        move = 0.0
        for side, g in H.arms().items():
            q_a, q_b = self.q(side, g, a), self.q(side, g, b)
            if q_a is None or q_b is None:
                return None
            move = max(move, float(self.costs.travel(side, q_a, q_b)))     # the arms move together
        return move

    def carry_to_air(self, H: Holding, source: ObjectState):
        """Carrying the object held as ``H`` from ``source`` to the poses of DP where every holding grasp reaches:
        ``(poses (P,), move (P,) s, release (P,) s, q_there (P, 7))`` (the release and the posture there of the last
        holding arm, in ``SIDES`` order), or None where there is none."""
        arms = H.arms()
        poses = None
        for side, grasp in arms.items():
            m = self.air_rows(side, grasp)[0]
            poses = m if poses is None else np.intersect1d(poses, m)
        if poses is None or not len(poses):
            return None
        move = np.zeros(len(poses))
        release = np.zeros(len(poses))
        for side, grasp in arms.items():
            q_src = self.q(side, grasp, source)
            if q_src is None:
                return None
            m, q, rows = self.air_rows(side, grasp)
            at = np.searchsorted(m, poses)
            move = np.maximum(move, self.costs.travel(side, q_src, q[at]))
            release = self.dp_hand(side)[rows[at]]
            q_there = q[at]
        return poses, move, release, q_there

    def pairs_free(self) -> np.ndarray:
        """DP's hand-pair table as bools (N_r, N_l), unpacked once."""
        if self._free is None:
            self._free = self.dp.pairs_free()
        return self._free

    def free_with(self, H: OneHand, grasps: np.ndarray) -> np.ndarray:
        """``(K,)`` bool: the other hand's ``grasps`` keep clear of the hand of ``H``."""
        free = self.pairs_free()
        return free[H.grasp, grasps] if H.side == "right" else free[grasps, H.grasp]

    def pairs(self, state: ObjectState, changed_from: TwoHands | None = None):
        """Right/left grasp pairs surviving at ``state`` with the hands apart, and the time to take them.

        ``changed_from``: the pair that put the object down there; both hands let go and take it
        again with other grasps (Harada's third kind of regrasp). ``(i, j, cost)`` or None.
        """
        if state not in self._pairs:
            r, l = self.reach("right", state), self.reach("left", state)
            ok_i, ok_j = np.nonzero(self.pairs_free()[np.ix_(r.grasp, l.grasp)])
            self._pairs[state] = (r.grasp[ok_i], l.grasp[ok_j],
                                  self.take("right", state)[ok_i] + self.take("left", state)[ok_j])
        i, j, cost = self._pairs[state]
        if changed_from is not None:     # each hand lets go and takes again, without going home
            keep = (i != changed_from.right) & (j != changed_from.left)
            i, j = i[keep], j[keep]
            cost = sum(self.regrasp(side, state, old, np.searchsorted(self.reach(side, state).grasp, new))
                       for side, old, new in (("right", changed_from.right, i), ("left", changed_from.left, j)))
        return (i, j, cost) if len(i) else None

    def air(self, m: int) -> AirPose:
        """The object state at pose ``m`` of DP (one per pose and query)."""
        if m not in self._air:
            self._air[m] = AirPose(self.dp.T_world_object[m], index=m)
        return self._air[m]

    def dp_rows(self, side: str):
        """DP's reachability of ``side`` by grasp: sorted grasps, their rows, each row's pose index."""
        key = ("dp_rows", side)
        cache = self.postures.cache
        if key not in cache:
            reach = self.dp.reach[side]
            pose_of = np.repeat(np.arange(len(reach.indptr) - 1), np.diff(reach.indptr))
            order = np.argsort(reach.grasp, kind="stable")
            cache[key] = (reach.grasp[order], order, pose_of)
        return cache[key]

    def air_rows(self, side: str, grasp: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows of DP's table of ``side`` for ``grasp``: (pose indices, joint values, row indices)."""
        sorted_grasp, order, pose_of = self.dp_rows(side)
        lo, hi = np.searchsorted(sorted_grasp, [grasp, grasp + 1])
        rows = order[lo:hi]
        return pose_of[rows], self.dp.reach[side].q[rows], rows

    def dp_home(self, side: str) -> np.ndarray:
        """``(N,)`` s, per row of DP's table of ``side``: between home and the row's posture. It depends on the
        database and the robot only, so it is kept across the queries of a session (``PostureSearch.cache``)."""
        key = ("dp_home", side)
        cache = self.postures.cache
        if key not in cache:
            q = self.dp.reach[side].q
            cache[key] = self.costs.from_home(side, q) if len(q) else np.zeros(0)
        return cache[key]

    def dp_hand(self, side: str) -> np.ndarray:
        """``(N,)`` s: :meth:`dp_home` and the fingers' close or open at the row's grasp (a take and a release have
        the same bound; kept across queries with the same motion parameters: the finger times follow them)."""
        key = ("dp_hand", side, self.costs.motion)
        cache = self.postures.cache
        if key not in cache:
            cache[key] = self.dp_home(side) + self.costs.fingers(side, self.dp.reach[side].grasp)
        return cache[key]

    def placements(self, two_hands: bool = False) -> tuple[TableRest, ...]:
        """The put-down placements (computed once, on first need), with every grasp DP's rest tables allow there IK'd.

        ``two_hands``: only those both arms reach where some right/left pair of DP's hand-pair
        table keeps both hands above the table.
        """
        if self._placements is None:
            started = time.perf_counter()
            rng = np.random.default_rng(self.seed)
            found = table_placements(self.postures, self.start.T_world_object, self.goal.T_world_object, self.params, rng)
            self._placements = tuple(TableRest(T, index=k, rest=int(r), fixture=f)
                                     for k, (T, r, f) in enumerate(zip(found.T_world_object, found.rest, found.fixture)))
            self.postures.clock.add("table_placements", started)
            for side in SIDES:
                free = self.dp.rest_free[side]
                n = len(self.postures.grasps[side].width)
                subsets = [np.flatnonzero(np.unpackbits(free[p.rest], count=n, bitorder="little"))
                           for p in self._placements]
                survivors = self.postures.survivors_many(side, self._placements, subsets) if subsets else []
                for p, s in zip(self._placements, survivors):
                    self._reach[(side, p)] = s
        if not two_hands:
            return self._placements
        return tuple(p for p in self._placements if self.pairs(p) is not None)

    @property
    def computed_placements(self) -> tuple[TableRest, ...] | None:
        """The put-down placements if the search has computed them, else None."""
        return self._placements

    def edge_count(self) -> int:
        """The number of edges of the whole graph of this query (every node, the put-downs computed, no change budget;
        two-handed picks and two-handed put-downs not counted): what a search that is not lazy would evaluate."""
        placements = self.placements()
        free = self.pairs_free()
        rests = (self.start, *placements)
        count = 0
        dp = self.dp
        for a in SIDES:
            b = SIDES[1 - SIDES.index(a)]
            air_grasps = np.bincount(dp.reach[a].grasp, minlength=len(self.postures.grasps[a].width))
            goal = set(self.reach(a, self.goal).grasp.tolist())
            count += len(self.reach(a, self.start).grasp)                                    # picks
            for o in rests:                                                                  # transfers from rests
                for i in self.reach(a, o).grasp.tolist():
                    count += (i in goal) + int(air_grasps[i]) + sum(
                        1 for p in placements if p is not o and self.row(a, i, p) is not None)
            for m in range(len(dp.T_world_object)):                                          # at DP poses
                g_a, g_b = dp.reach[a].at(m)[0], dp.reach[b].at(m)[0]
                pairs = free[np.ix_(g_a, g_b)] if a == "right" else free[np.ix_(g_b, g_a)].T
                count += int(pairs.sum()) * 2                                                # joins, and leaves
                count += int(np.isin(g_a, list(goal)).sum()) + len(g_a) * len(placements)    # transfers on
            for p in placements:                                                             # changes at put-downs
                n = len(self.reach("right", p).grasp) + len(self.reach("left", p).grasp)
                count += len(self.reach(a, p).grasp) * (n - 1)
        return count

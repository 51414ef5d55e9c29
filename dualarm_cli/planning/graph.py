"""The manipulation graph (Harada, Sec. I and III): any sequence of grasp changes, by search.

The object goes from the start to the goal through a graph whose nodes are (object state,
holding state, phase) (:mod:`.states`) and whose edges are the motions between them
(:mod:`.edges`: pick, transfer, a hand joining or leaving in the air at a pose of ``DP``, a
handover, a put-down and regrasp with one hand or both, a hand joining or leaving the resting
object). Weights are durations in seconds (:mod:`.costs`): estimates from joint distances and
velocity limits, replaced by the motion layer's planned durations when a motion planner is
given. The search is A* with lazy edges: IK at a state runs when the search first needs it
(the start and goal at once, the put-down placements when the queue reaches one), and the
collision check of a two-handed posture, the static equilibrium of a heavy object between
two grasps (:mod:`.holds`) and the motion of an edge run when the search takes that edge; a
failed edge is dropped and the search goes on. The first goal reached is the cheapest plan.
Plans make at most ``max_grasp_changes`` grasp changes, or exactly the forced sequence.
Joint values in radians, poses (4, 4) in metres, masses in kg, durations in s.
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError, NoSolution
from ..io.robotfile import SIDES
from ..params import GraphParams, MotionParams
from ..poses import transform_points
from .costs import DurationModel
from .edges import CHANGES, EDGE_KINDS, HANDOVER, JOIN, Edge, Fanout, Pick, Visit
from .holds import pad_contacts, two_hand_hold
from .postures import ArmPosture, KeyPosture, PostureResult, PostureSearch, Survivors
from .states import AirPose, Goal, Holding, Node, ObjectState, OneHand, Phase, TableRest, TwoHands

HOLDINGS = ("right", "left", "both")


@dataclass(frozen=True)
class TablePlacements:
    """Stable rests on horizontal fixture faces: ``T_world_object`` (P, 4, 4), ``rest`` (P,) index into DP's rests.

    ``fixture`` (P,) names the fixture each one stands on.
    """

    T_world_object: np.ndarray
    rest: np.ndarray
    fixture: tuple[str, ...]


def find(sorted_grasp: np.ndarray, grasp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each of ``grasp`` (K,) sits in the ascending, non-empty ``sorted_grasp`` (indices clipped into it) and
    whether it is there: ``(k, found)``."""
    k = np.minimum(np.searchsorted(sorted_grasp, grasp), len(sorted_grasp) - 1)
    return k, sorted_grasp[k] == grasp


def surface_points(search: PostureSearch, params: GraphParams, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(n, 3)`` sampled uniformly by area on the fixtures' upward faces (world), and their fixture index ``(n,)``."""
    tris, owner = [], []
    for k, o in enumerate(search.obstacles):
        t = transform_points(o.T_world_obstacle, o.vertices)[o.faces]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        length = np.linalg.norm(n, axis=1)
        up = (length > 0) & (n[:, 2] > params.surface_normal_z * np.maximum(length, 1e-300))
        tris.append(t[up])
        owner.append(np.full(int(up.sum()), k))
    tris, owner = np.concatenate(tris), np.concatenate(owner)
    if not len(tris):
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    pick = rng.choice(len(tris), size=params.table_samples, p=area / area.sum())
    u, v = rng.random((2, params.table_samples))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tris[pick]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0]), owner[pick]


def table_placements(search: PostureSearch, T_world_start: np.ndarray, T_world_goal: np.ndarray,
                     params: GraphParams, rng: np.random.Generator) -> TablePlacements:
    """Up to ``table_placements`` stable rests of ``DP`` on the fixtures, where the arms reach, clear of the fixtures.

    Positions are sampled on upward fixture faces and kept when an arm's shoulder is within
    its reach (plus the tool offset) of them; those both arms reach come first, then the
    ones nearest the midpoint of start and goal. Each gets the next rest (largest margin
    first) and a random yaw, the centre of mass above the point, the object touching the
    face; it must pass the goal's test (:meth:`PostureSearch.rest`: sinking into no fixture
    deeper than the allowance, resting stably on the points where it touches).
    """
    rests = search.dp.T_plane_object
    points, owner = surface_points(search, params, rng)
    yaw = rng.uniform(-np.pi, np.pi, len(points))
    empty = TablePlacements(np.zeros((0, 4, 4)), np.zeros(0, np.int64), ())
    if not len(rests) or not len(points):
        return empty
    reach = np.array([np.linalg.norm(points - arm.chain.shoulder, axis=1)
                      <= arm.chain.reach + np.linalg.norm(arm.chain.p_tool) for arm in search.robot.arms.values()])
    middle = 0.5 * (T_world_start[:3, 3] + T_world_goal[:3, 3])
    order = np.lexsort((np.linalg.norm(points[:, :2] - middle[:2], axis=1), ~reach.all(axis=0)))
    order = order[reach.any(axis=0)[order]]
    rest = np.arange(len(order)) % len(rests)
    T = np.tile(np.eye(4), (len(order), 1, 1))
    c, s = np.cos(yaw[order]), np.sin(yaw[order])
    T[:, 0, :2], T[:, 1, :2] = np.stack([c, -s], axis=1), np.stack([s, c], axis=1)   # turned about z
    T[:, :3, 3] = points[order]
    T = T @ rests[rest]
    keep = []
    for k in range(len(T)):
        if search.rest(T[k]).ok:
            keep.append(k)
            if len(keep) == params.table_placements:
                break
    keep = np.array(keep, dtype=np.int64)
    return TablePlacements(T[keep], rest[keep], tuple(search.obstacles[owner[order[k]]].name for k in keep))


@dataclass(frozen=True)
class Strategy:
    """``auto`` (``sequence`` None: any grasp changes up to ``max_changes``) or a forced ``sequence`` of changes.

    A forced plan without a change names its holding in ``holding`` (``right``, ``left``, ``both``).
    """

    sequence: tuple[str, ...] | None
    holding: str | None
    max_changes: int
    excluded: tuple[str, ...] = ()

    @classmethod
    def parse(cls, text: str, max_changes: int) -> Strategy:
        """``auto``, ``right``, ``left``, ``both``, or grasp changes joined by ``+`` (CONTRACT.md)."""
        if isinstance(max_changes, bool) or not isinstance(max_changes, int) or max_changes < 0:
            raise InputError(f"--max-grasp-changes {max_changes}: must be a whole number >= 0")
        text = str(text).strip()
        if text == "auto":
            return cls(None, None, max_changes)
        if text in HOLDINGS:
            return cls((), text, 0)
        tokens = tuple(t.strip() for t in text.split("+"))
        bad = [t for t in tokens if t not in CHANGES]
        if bad:
            raise InputError(f"--strategy {text}: {', '.join(repr(t) for t in bad)} is not a grasp change; give auto, "
                             f"one of {', '.join(HOLDINGS)}, or changes joined by + from {', '.join(CHANGES)} "
                             "(e.g. handover+place-regrasp)")
        return cls(tokens, None, len(tokens))

    @property
    def text(self) -> str:
        return "auto" if self.sequence is None else (self.holding or "+".join(self.sequence))

    def allows(self, progress: int, token: str) -> bool:
        """Whether a path after ``progress`` changes may make change ``token`` next."""
        if self.sequence is None:
            return progress < self.max_changes and token not in self.excluded
        return progress < len(self.sequence) and self.sequence[progress] == token

    def may_change(self, progress: int, tokens) -> bool:
        return any(self.allows(progress, t) for t in tokens)

    def pending(self, progress: int, token: str) -> bool:
        """After a hand joined in the air (change ``progress - 1``): whether that change may be ``token``."""
        if self.sequence is None:
            return token not in self.excluded
        return self.sequence[progress - 1] == token

    def done(self, progress: int) -> bool:
        """Whether a path may end after ``progress`` changes."""
        return self.sequence is None or progress == len(self.sequence)

    def joins_only(self, progress: int) -> bool:
        """Whether the changes still to come after ``progress`` are all a second hand joining (a forced sequence)."""
        return self.sequence is not None and progress < len(self.sequence) and \
            all(t == JOIN for t in self.sequence[progress:])


class ManipulationGraph:
    """The manipulation graph of one query on a :class:`PostureSearch`; :meth:`search` finds the cheapest plan.

    ``motion``: anything with ``edge(before, after) -> EdgeMotion`` (``.duration`` s) raising
    :class:`NoSolution` when it fails (docs/motion.md); None: estimated durations only.
    ``motion_params``: the motion layer's parameters, which the duration bounds follow.
    """

    def __init__(self, postures: PostureSearch, start: ObjectState, goal: Goal, strategy: Strategy,
                 mass: float, params: GraphParams = GraphParams(), seed: int = 0, motion=None,
                 motion_params: MotionParams = MotionParams()):
        self.ps = postures
        self.start, self.goal = start, goal
        self.budget = strategy
        self.params = params
        self.seed = seed
        self.motion = motion
        self.mass = mass
        self.payload = float(postures.robot.spec.payload_kg)
        self.heavy = mass > self.payload
        self.one_hand_ok = not self.heavy
        # the arms move one after the other for the rest of any plan: no two-handed carry can come
        self.sequential = self.one_hand_ok and not any(strategy.allows(p, JOIN) for p in range(strategy.max_changes))
        self.costs = DurationModel(postures.robot, postures.grasps, motion_params)   # the motion layer's openings
        self.notes: dict[str, str] = {}
        self.failed_checks = 0
        self.evaluated = 0
        self.searches = 0           # A* runs after the first (their paths' motions failed or cost too much)
        self.motions: dict[tuple[Node, Node], object] = {}
        self.finishes: dict[Node, object] = {}   # goal posture -> its release and retreat (False: failed)
        self.begins: dict[Node, object] = {}     # pick posture -> the motion into it from the initial posture (False: failed)
        self._reach: dict[tuple[str, ObjectState], Survivors] = {}
        self._air: dict[int, AirPose] = {}
        self._tables: tuple[TableRest, ...] | None = None
        self._posture_ok: dict[tuple[ObjectState, Holding], bool] = {}
        self._free: np.ndarray | None = None
        self._handover_bound: dict[str, np.ndarray] = {}
        self._goal_ends: dict[str, tuple[float, float, float]] = {}
        self._h_change: dict[tuple[str, ObjectState | None, int], np.ndarray] = {}
        self._h_rows: dict[tuple[str, ObjectState | None, bool], tuple[np.ndarray, np.ndarray]] = {}
        self._put_down: dict[tuple[str, bool], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._after: dict[tuple[str, int], np.ndarray] = {}
        self._onward: dict[tuple[str, TableRest, bool], np.ndarray] = {}
        self._key_postures: dict[Node, KeyPosture] = {}
        self._pairs: dict[ObjectState, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._stopped: list[tuple[float, Visit]] = []

    # -- what the nodes need -----------------------------------------------------------------

    def reach(self, side: str, state: ObjectState) -> Survivors:
        """The grasps of ``side`` with a collision-free IK solution with the object at ``state`` (cached)."""
        key = (side, state)
        if key not in self._reach:
            self._reach[key] = state.survivors(side, self.ps)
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

    def pairs_free(self) -> np.ndarray:
        """DP's hand-pair table as bools (N_r, N_l), unpacked once."""
        if self._free is None:
            self._free = self.ps.dp.pairs_free()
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
        if m not in self._air:
            self._air[m] = AirPose(self.ps.dp.T_world_object[m], index=m)
        return self._air[m]

    def _rows(self, side: str):
        """DP's reachability of ``side`` by grasp: sorted grasps, their rows, each row's pose index."""
        key = ("dp_rows", side)
        if key not in self.ps.cache:
            reach = self.ps.dp.reach[side]
            pose_of = np.repeat(np.arange(len(reach.indptr) - 1), np.diff(reach.indptr))
            order = np.argsort(reach.grasp, kind="stable")
            self.ps.cache[key] = (reach.grasp[order], order, pose_of)
        return self.ps.cache[key]

    def _air_rows(self, side: str, grasp: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows of DP's table of ``side`` for ``grasp``: (pose indices, joint values, row indices)."""
        sorted_grasp, order, pose_of = self._rows(side)
        lo, hi = np.searchsorted(sorted_grasp, [grasp, grasp + 1])
        rows = order[lo:hi]
        return pose_of[rows], self.ps.dp.reach[side].q[rows], rows

    def dp_home(self, side: str) -> np.ndarray:
        """``(N,)`` s, per row of DP's table of ``side``: between home and the row's posture. It depends on the
        database and the robot only, so it is kept across the queries of a session (``PostureSearch.cache``)."""
        key = ("dp_home", side)
        if key not in self.ps.cache:
            q = self.ps.dp.reach[side].q
            self.ps.cache[key] = self.costs.from_home(side, q) if len(q) else np.zeros(0)
        return self.ps.cache[key]

    def dp_hand(self, side: str) -> np.ndarray:
        """``(N,)`` s: :meth:`dp_home` and the fingers' close or open at the row's grasp (a take and a release have
        the same bound; kept across queries with the same motion parameters: the finger times follow them)."""
        key = ("dp_hand", side, self.costs.motion)
        if key not in self.ps.cache:
            self.ps.cache[key] = self.dp_home(side) + self.costs.fingers(side, self.ps.dp.reach[side].grasp)
        return self.ps.cache[key]

    def handover_bound(self, side: str) -> np.ndarray:
        """``(M,)`` s: per pose of DP, the least time for ``side`` to take the object there and carry it straight to
        the goal and let go (the hand-pair table left out: a lower bound of every handover to ``side`` there)."""
        if side not in self._handover_bound:
            reach, goal = self.ps.dp.reach[side], self.reach(side, self.goal)
            bound = np.full(len(reach.indptr) - 1, np.inf)
            if len(goal.grasp) and len(reach.grasp):
                k, found = find(goal.grasp, reach.grasp)
                hit = np.flatnonzero(found)
                kk, g = k[hit], reach.grasp[hit]
                q_g = goal.q[kk]
                t = self.dp_hand(side)[hit] + self.costs.travel(side, reach.q[hit], q_g) + self.costs.release(side, q_g, g)
                np.minimum.at(bound, self._rows(side)[2][hit], t)
            self._handover_bound[side] = bound
        return self._handover_bound[side]

    def air_bound(self, side: str) -> np.ndarray:
        """``(M,)`` s: a lower bound of the time ``side`` needs to take the object at each pose of DP."""
        key = ("air_bound", side, self.costs.motion)
        if key not in self.ps.cache:
            bound = np.full(len(self.ps.dp.reach[side].indptr) - 1, np.inf)
            np.minimum.at(bound, self._rows(side)[2], self.dp_hand(side))
            self.ps.cache[key] = bound
        return self.ps.cache[key]

    # -- lower bounds of what a plan still needs (A*'s heuristic, admissible: docs/graph.md, "Search") ----------

    def goal_ends(self, side: str) -> tuple[float, float, float]:
        """For ``side`` at the goal, over its surviving grasps there: the least release (open, home), the least time
        from home to the grasp, and the least of both together (s); inf where no grasp of ``side`` survives."""
        if side not in self._goal_ends:
            g = self.reach(side, self.goal)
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
        """``(K,)`` s: carrying with ``side``'s surviving grasps ``rows`` (indices into :meth:`reach`) from ``state``
        straight to the goal and letting go there; inf where the grasp does not survive at the goal."""
        s, goal = self.reach(side, state), self.reach(side, self.goal)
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
        out = self.direct(side, state, rows) if self.budget.done(progress) else np.full(len(rows), np.inf)
        if self.budget.joins_only(progress):
            # the other hand joins and both carry on: this hand keeps its grasp to the goal (its own moves there add
            # up to at least the direct carry), the other closes on the object and both let go
            other = self.goal_ends(SIDES[1 - SIDES.index(side)])[0]
            out = np.minimum(out, self.direct(side, state, rows) + self.costs.least_fingers() + other)
        elif self.budget.may_change(progress, CHANGES):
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
        more = min(self.budget.max_changes - progress, 2)
        if isinstance(state, AirPose):
            indptr = self.ps.dp.reach[side].indptr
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
                reach = self.ps.dp.reach[side]
                q, grasp = reach.q, reach.grasp
                gone = self.dp_home(side)
            else:
                s = self.reach(side, state)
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
        goal = self.reach(side, self.goal)
        out = np.full(len(q), np.inf)
        if not len(goal.grasp):
            return out
        release = self.costs.release(side, goal.q, goal.grasp)[None]
        block = max(1, 2 ** 18 // len(goal.grasp))
        for lo in range(0, len(q), block):
            rows = q[lo:lo + block]
            out[lo:lo + len(rows)] = np.min(self.costs.travel(side, rows[:, None], goal.q[None]) + release, axis=1)
        return out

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
            there = [p for p in self.tables() if len(self.reach(side, p).grasp)] \
                if len(self.reach(side, self.goal).grasp) else []
            grasp = np.concatenate([self.reach(side, p).grasp for p in there] + [np.zeros(0, np.int64)])
            q = np.concatenate([self.reach(side, p).q for p in there] + [np.zeros((0, self.ps.dp.reach[side].q.shape[1]))])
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
            s = self.reach(side, p)
            onward = self.direct(side, p, np.arange(len(s.grasp))) if last else self.to_goal(side, s.q)
            pairs = self.costs.travel(side, s.q[:, None], s.q[None]) + onward[None]
            np.fill_diagonal(pairs, np.inf)
            self._onward[key] = pairs.min(axis=1) if len(s.grasp) else np.zeros(0)
        return self._onward[key]

    def after_handover(self, side: str, poses: np.ndarray, progress: int) -> np.ndarray:
        """``(len(poses),)`` s: a lower bound, per pose of DP, of a plan's rest after ``side`` took the object there from
        the other hand (that hand's release not included; the change made is number ``progress``) when another
        grasp change follows: ``side``'s least take there plus :meth:`h_change` of that grasp. Computed for all
        of DP's poses at once, on first need."""
        key = (side, progress)
        if key not in self._after:
            t = self.dp_hand(side) + self._h_change_of(side, None, min(self.budget.max_changes - progress, 2))
            after = np.full(len(self.ps.dp.reach[side].indptr) - 1, np.inf)
            np.minimum.at(after, self._rows(side)[2], t)
            self._after[key] = after
        return self._after[key][poses]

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
        last = self.budget.max_changes - progress == 1
        out = np.full(len(i), np.inf)
        for p in [state] if arrived else [p for p in self.tables(two_hands=True) if p is not state]:
            carry, onward, ok = np.zeros(len(i)), {}, np.ones(len(i), bool)
            for side, grasps, other in (("right", i, "left"), ("left", j, "right")):
                there = self.reach(side, p)
                if not len(there.grasp):
                    ok[:] = False
                    break
                k, found = find(there.grasp, grasps)
                ok &= found
                onward[side] = self.regrasp_onward(side, p, last)[k] + self.goal_ends(other)[0]
                if not arrived:
                    here = self.reach(side, state)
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
        if self.budget.done(progress):
            t, release = np.zeros(len(i)), np.zeros(len(i))
            ok = np.ones(len(i), bool)
            for side, grasps in (("right", i), ("left", j)):
                s, goal = self.reach(side, state), self.reach(side, self.goal)
                if not len(goal.grasp):
                    return self.pair_change(state, i, j, progress) if self.budget.may_change(progress, CHANGES) else out
                ks = np.searchsorted(s.grasp, grasps)
                kg, found = find(goal.grasp, grasps)
                ok &= found
                t = np.maximum(t, self.costs.travel(side, s.q[ks], goal.q[kg]))
                release = release + self.costs.release(side, goal.q[kg], grasps)
            out = np.where(ok, t + release, np.inf)
        if self.budget.may_change(progress, CHANGES):
            out = np.minimum(out, self.pair_change(state, i, j, progress))
        return out

    def h_join(self, H: OneHand, state: ObjectState, grasps: np.ndarray, progress: int) -> np.ndarray:
        """Lower bounds (s) for the two-hand holds at ``state`` made by the other hand joining ``H`` with ``grasps``
        ``(K,)`` (change number ``progress``) when both carry on: :meth:`h_pair` of those pairs."""
        mine = np.full(len(grasps), H.grasp)
        i, j = (mine, grasps) if H.side == "right" else (grasps, mine)
        return self.h_pair(state, i, j, progress)

    def air_fanouts(self, kind, visit: Visit, g: float):
        """Transfers from ``visit`` to the poses of DP where its holding reaches (a grasp change follows there)."""
        H, src = visit.node.holding, visit.node.state
        arms = H.arms()
        poses = None
        for side, grasp in arms.items():
            m = self._air_rows(side, grasp)[0]
            poses = m if poses is None else np.intersect1d(poses, m)
        if poses is None or not len(poses):
            return
        move = np.zeros(len(poses))
        release = np.zeros(len(poses))
        for side, grasp in arms.items():
            q_src = self.q(side, grasp, src)
            if q_src is None:
                return
            m, q, rows = self._air_rows(side, grasp)
            at = np.searchsorted(m, poses)
            move = np.maximum(move, self.costs.travel(side, q_src, q[at]))
            release = self.dp_hand(side)[rows[at]]
            q_there = q[at]
        if isinstance(H, OneHand):
            # the other hand takes it there; then this one lets go (a handover) or both carry on (a join)
            b, budget, p = H.other, self.budget, visit.progress
            h = np.full(len(poses), np.inf)
            if budget.allows(p, HANDOVER):
                # the taker carries it straight to the goal only if the plan may end after this change
                over = self.handover_bound(b)[poses] if budget.done(p + 1) else np.full(len(poses), np.inf)
                if budget.may_change(p + 1, CHANGES):
                    over = np.minimum(over, self.after_handover(b, poses, p + 1))
                h = release + over
            if budget.allows(p, JOIN):
                join = self.air_bound(b)[poses] + self.h_two()
                if budget.joins_only(p):
                    # both carry on to the goal (as :meth:`h_one` bounds it before): this hand's carry from the pose
                    # with its grasp, the other's take there and release at the goal (consistent with that bound:
                    # travel obeys the triangle inequality)
                    q_goal = self.q(H.side, H.grasp, self.goal)
                    carry = np.full(len(poses), np.inf) if q_goal is None else (
                        self.costs.travel(H.side, q_there, q_goal) + self.costs.release(H.side, q_goal, H.grasp))
                    join = np.maximum(join, self.air_bound(b)[poses] + carry + self.goal_ends(b)[0])
                h = np.minimum(h, join)
        else:
            h = np.full(len(poses), self.h_two())
        yield Fanout(g, move, h, lambda k, c: Edge(
            kind, visit, Visit(Node(self.air(int(poses[k])), H, Phase.ARRIVED), visit.progress), c))

    def h_table(self, H: Holding, state: ObjectState, progress: int, arrived: bool = False) -> float:
        """Lower bound (s) at a put-down (``arrived`` there), or before going to one, held as ``H`` at ``state``: a grasp
        change follows."""
        if isinstance(H, OneHand):
            row = self.row(H.side, H.grasp, state)
            if self.budget.joins_only(progress):     # the other hand joins at the rest: as :meth:`h_one` bounds it
                return float(self.h_one(H.side, state, np.array([row]), progress)[0])
            return float(self.h_change(H.side, state, progress)[row])
        return float(self.pair_change(state, np.array([H.right]), np.array([H.left]), progress, arrived)[0])

    def deferred_tables(self, kind, visit: Visit, g: float) -> Fanout:
        """One heap entry standing for the put-downs from ``visit``: the placements are computed when it comes up."""
        def expand(k, c):
            self._pending.extend(self.table_fanouts(kind, visit, g))
            return None
        return Fanout(g, np.zeros(1), np.array([self.h_table(visit.node.holding, visit.node.state, visit.progress)]), expand)

    def table_fanouts(self, kind, visit: Visit, g: float):
        H, src = visit.node.holding, visit.node.state
        tables = [p for p in self.tables(two_hands=isinstance(H, TwoHands)) if p is not src]
        costs = [self.carry(H, src, p) for p in tables]
        keep = [k for k, c in enumerate(costs) if c is not None]
        if keep:
            h = np.array([self.h_table(H, tables[k], visit.progress, arrived=True) for k in keep])
            yield Fanout(g, np.array([costs[k] for k in keep]), h, lambda k, c: Edge(
                kind, visit, Visit(Node(tables[keep[k]], H, Phase.ARRIVED), visit.progress), c))

    def tables(self, two_hands: bool = False) -> tuple[TableRest, ...]:
        """The put-down placements (computed once, on first need), with every grasp DP's rest tables allow there IK'd.

        ``two_hands``: only those both arms reach where some right/left pair of DP's hand-pair
        table keeps both hands above the table.
        """
        if self._tables is None:
            started = time.perf_counter()
            rng = np.random.default_rng(self.seed)
            found = table_placements(self.ps, self.start.T_world_object, self.goal.T_world_object, self.params, rng)
            self._tables = tuple(TableRest(T, index=k, rest=int(r), fixture=f)
                                 for k, (T, r, f) in enumerate(zip(found.T_world_object, found.rest, found.fixture)))
            self.ps.clock("table_placements", started)
            for side in SIDES:
                free = self.ps.dp.rest_free[side]
                n = len(self.ps.grasps[side].width)
                subsets = [np.flatnonzero(np.unpackbits(free[p.rest], count=n, bitorder="little")) for p in self._tables]
                for p, s in zip(self._tables, self.ps.survivors_many(side, self._tables, subsets) if subsets else []):
                    self._reach[(side, p)] = s
        if not two_hands:
            return self._tables
        return tuple(p for p in self._tables if self.pairs(p) is not None)

    # -- lazy checks --------------------------------------------------------------------------

    def posture_ok(self, node: Node) -> bool:
        """The two-handed posture of ``node``: collision-free (both arms, fixtures, the object), and for an object
        heavier than one arm's payload, held in static equilibrium with each hand within its payload."""
        H, state = node.holding, node.state
        if not isinstance(H, TwoHands):
            return True
        key = (state, H)
        if key in self._posture_ok:
            return self._posture_ok[key]
        if self.failed_checks >= self.params.max_posture_checks:
            self.notes["checks"] = f"gave up after {self.failed_checks} colliding or unbalanced two-handed postures"
            return False
        arms = self.arm_postures(H, state)
        ok = not self.ps.posture_collides(arms, state.T_world_object, object_fixtures=not state.resting)
        if ok and self.heavy:
            ok = self.holds(H, state)
            if not ok:
                self.notes["hold"] = ("two-handed holds: some pairs cannot hold the object in equilibrium with each "
                                      f"hand within its {self.payload:g} kg payload")
        self.failed_checks += not ok
        self._posture_ok[key] = ok
        return ok

    def holds(self, H: TwoHands, state: ObjectState) -> bool:
        """The object at ``state`` in equilibrium between the two grasps of ``H``, each arm within its payload."""
        T = state.T_world_object
        points, normals = [], []
        for side, g in H.arms().items():
            grasps = self.ps.grasps[side]
            p, n = pad_contacts(T, grasps.T_object_tool[g], grasps.contacts[g],
                                self.ps.robot.spec.arms[side].gripper.closing_axis)
            points.append(p)
            normals.append(n)
        com = transform_points(T, self.ps.mesh.com[None])[0]
        return two_hand_hold(np.array(points), np.array(normals), com, self.mass, (self.payload, self.payload),
                             self.ps.pad_friction, force_cap=self.params.hold_force_cap).feasible

    def arm_postures(self, H: Holding, state: ObjectState) -> dict[str, ArmPosture]:
        return {side: ArmPosture(g, self.q(side, g, state)) for side, g in H.arms().items()}

    def key_posture(self, node: Node) -> KeyPosture:
        """The plan step of a key node (one record per node: the motion planner and the result share it)."""
        if node not in self._key_postures:
            self._key_postures[node] = KeyPosture(node.step_name, node.state.T_world_object,
                                                  self.arm_postures(node.holding, node.state),
                                                  resting=node.state.resting)
        return self._key_postures[node]

    # -- the search --------------------------------------------------------------------------

    def search(self, picks: tuple[str, ...]) -> PostureResult | None:
        """The cheapest plan whose pick holds the object as one of ``picks`` (``right``, ``left``, ``both``).

        With a motion planner, lazily along whole paths (LazySP's forward selector): A* over the
        edges' lower bounds and the durations planned so far gives the cheapest path; the
        motions of its unplanned edges are planned in order; an edge whose motion fails is
        dropped. The path is the plan once its planned cost is within
        ``GraphParams.motion_suboptimality`` of that search's cost (a lower bound of every
        plan's), else the search runs again with what it learned.
        """
        started = time.perf_counter()
        while True:
            found = self._astar(picks)
            if found is None or self.motion is None:
                break
            goal, closed = found
            keys = [v for v in self._path(goal, closed) if v.node.is_key]
            cost = closed[keys[0]][1]     # the path's cost with its motions' durations
            for a, b in zip(keys, keys[1:]):
                motion = self._edge_motion(a.node, b.node)
                if motion is None:
                    break
                cost += float(motion.duration) + closed[b][0].finish
            else:
                if cost <= self.params.motion_suboptimality * closed[goal][1] + 1e-9 \
                        and self._end_motion("finish", goal.node) is not False \
                        and self._end_motion("begin", keys[0].node) is not False:
                    closed[goal] = (closed[goal][0], cost)
                    break
            self.searches += 1
        self.ps.clock("graph_search", started)
        if found is None:
            return None
        return self._result(*found)

    def _astar(self, picks: tuple[str, ...]):
        """One A* from the picks to the goal: ``(goal visit, closed)``, or None. Edges between key postures cost
        their planned duration where planned (and are dropped where it failed), their lower bound elsewhere."""
        heap: list = []
        counter = itertools.count()
        closed: dict[Visit, tuple[Edge, float]] = {}
        self._pending: list[Fanout] = []

        def push(fanout: Fanout) -> None:
            if len(fanout):
                heapq.heappush(heap, (fanout.next_f(), next(counter), fanout, None))

        for fanout in Pick(picks).fanouts(self, None, 0.0):
            push(fanout)
        taken = 0                   # edges evaluated by this A* (the cap is per run; self.evaluated: all runs)
        while heap:
            f, _, fanout, evaluated = heapq.heappop(heap)
            if fanout is not None:
                g = fanout.g + float(fanout.costs[fanout.order[fanout.at]])
                edge = fanout.take()
                if not fanout.exhausted:
                    push(fanout)
                for more in self._pending:
                    push(more)
                self._pending.clear()
                if edge is None:
                    continue
            else:
                edge, g = evaluated
            target = edge.target
            if target in closed or (fanout is not None and edge.kind.superseded(self, edge, closed)):
                continue
            if fanout is not None:       # first time up: the lazy checks, then the planned motion
                if taken >= self.params.max_edges:
                    self.notes["edges"] = (f"gave up after evaluating {taken} edges (GraphParams.max_edges): "
                                           "no plan within them")
                    break
                self.evaluated += 1
                taken += 1
                if edge.source is not None and not self.posture_ok(edge.source.node):
                    continue
                if not edge.kind.check(self, edge):
                    continue
                planned = self._plan_motion(edge, closed)
                if planned is False:
                    continue
                if planned is not None and planned > g + 1e-9:
                    heapq.heappush(heap, (planned, next(counter), None, (edge, planned)))
                    continue
                g = g if planned is None else planned
            closed[target] = (edge, g)
            if isinstance(target.node.state, Goal):
                return target, closed
            grew = False
            for kind in EDGE_KINDS:
                for out in kind.fanouts(self, target, g):
                    grew |= len(out) > 0
                    push(out)
            if not grew:
                self._stopped.append((g, target, closed))
        return None

    def _previous_key(self, visit: Visit, closed) -> Visit:
        while not visit.node.is_key:
            visit = closed[visit][0].source
        return visit

    def _plan_motion(self, edge: Edge, closed):
        """The planned cost (s) of the path to ``edge.target`` when the target is a key posture whose motion from the
        previous key posture is planned: False if that motion failed; None when not planned (or no motion planner)."""
        if self.motion is None or not edge.target.node.is_key:
            return None
        if self.finishes.get(edge.target.node, True) is False or self.begins.get(edge.target.node, True) is False:
            return False                   # the goal posture whose release and retreat failed, the pick not reached
        if edge.source is None:
            return None
        before = self._previous_key(edge.source, closed)
        key = (before.node, edge.target.node)
        if key not in self.motions:
            return None
        planned = self.motions[key]
        if planned is None:
            return False
        return closed[before][1] + float(planned.duration) + edge.finish

    def _edge_motion(self, before: Node, after: Node):
        """The motion between two key nodes, planned once (None: it failed, the reason kept in the notes)."""
        key = (before, after)
        if key not in self.motions:
            try:
                self.motions[key] = self.motion.edge(self.key_posture(before), self.key_posture(after))
            except NoSolution as exc:
                self.motions[key] = None
                self.notes["motion"] = f"motion: {exc.reason}"
        return self.motions[key]

    def _end_motion(self, method: str, node: Node):
        """The motion into the pick posture ``node`` from the robot's initial posture (``method`` "begin") or the release
        and retreat from the goal posture ``node`` ("finish"), planned once when the motion planner has that method
        (False: it failed, so the search drops every edge into that posture; None: not planned by the graph)."""
        if not hasattr(self.motion, method):
            return None
        done = self.begins if method == "begin" else self.finishes
        if node not in done:
            try:
                done[node] = getattr(self.motion, method)(self.key_posture(node))
            except NoSolution as exc:
                done[node] = False
                self.notes[method] = f"motion: {exc.reason}"
        return done[node]

    @staticmethod
    def _path(goal: Visit, closed) -> list[Visit]:
        path = [goal]
        while closed[path[-1]][0].source is not None:
            path.append(closed[path[-1]][0].source)
        path.reverse()
        return path

    def _result(self, goal: Visit, closed) -> PostureResult:
        path = self._path(goal, closed)
        tokens: list[str] = []
        for visit in path[1:]:
            edge = closed[visit][0]
            if edge.token == HANDOVER:
                tokens[-1] = HANDOVER             # the hand that held it lets go after the other joined
            elif edge.token is not None:
                tokens.append(edge.token)
        keys = [v for v in path if v.node.is_key]
        postures = tuple(self.key_posture(v.node) for v in keys)
        motions = ()
        if self.motion is not None:
            motions = tuple(self.motions[(a.node, b.node)] for a, b in zip(keys, keys[1:]))
        strategy = "+".join(tokens) if tokens else path[0].node.holding.name
        finish = self.finishes.get(goal.node) or None
        begin = self.begins.get(keys[0].node) or None
        return PostureResult(strategy, float(closed[goal][1]), postures, motions, finish, begin)

    def edge_count(self) -> int:
        """The number of edges of the whole graph of this query (every node, the put-downs computed, no change budget;
        two-handed picks and two-handed put-downs not counted): what a search that is not lazy would evaluate."""
        tables = self.tables()
        free = self.pairs_free()
        rests = (self.start, *tables)
        count = 0
        dp = self.ps.dp
        for a in SIDES:
            b = SIDES[1 - SIDES.index(a)]
            air_grasps = np.bincount(dp.reach[a].grasp, minlength=len(self.ps.grasps[a].width))
            goal = set(self.reach(a, self.goal).grasp.tolist())
            count += len(self.reach(a, self.start).grasp)                                    # picks
            for o in rests:                                                                  # transfers from rests
                for i in self.reach(a, o).grasp.tolist():
                    count += (i in goal) + int(air_grasps[i]) + sum(
                        1 for p in tables if p is not o and self.row(a, i, p) is not None)
            for m in range(len(dp.T_world_object)):                                          # at DP poses
                g_a, g_b = dp.reach[a].at(m)[0], dp.reach[b].at(m)[0]
                pairs = free[np.ix_(g_a, g_b)] if a == "right" else free[np.ix_(g_b, g_a)].T
                count += int(pairs.sum()) * 2                                                # joins, and leaves
                count += int(np.isin(g_a, list(goal)).sum()) + len(g_a) * len(tables)        # transfers on
            for p in tables:                                                                 # changes at put-downs
                n = len(self.reach("right", p).grasp) + len(self.reach("left", p).grasp)
                count += len(self.reach(a, p).grasp) * (n - 1)
        return count

    # -- why there is no plan --------------------------------------------------------------

    def reason(self) -> str:
        """The failing stages: each grasp filter's counts, then where the cheapest partial plans stopped."""
        for state in (self.start, self.goal):
            for side in SIDES:
                self.reach(side, state)
        stages = self.ps.describe_filters((self.start, self.goal))
        for state in (self.goal, self.start):
            if not any(len(self.reach(s, state).grasp) for s in SIDES):
                stages.insert(0, f"stage {state} grasps: no grasp of either hand is reachable and collision-free "
                                 f"at the {state}")
                break
        for side in SIDES:
            common = np.intersect1d(self.reach(side, self.start).grasp, self.reach(side, self.goal).grasp)
            stages.append(f"one {side} arm: {len(common)} grasps survive at both poses")
        if self._tables is not None:
            counts = {s: sum(len(self.reach(s, p).grasp) for p in self._tables) for s in SIDES}
            stages.append(f"put-downs: {len(self._tables)} table placements, right/left grasps surviving there "
                          f"{counts['right']}/{counts['left']}")
        stops = sorted(self._stopped, key=lambda item: item[0])[:3]
        if stops:
            stages.append("cheapest partial plans stopped at: " + "; ".join(
                f"{_describe_path(v, closed)} ({g:.2f} s, no edge out within the strategy)" for g, v, closed in stops))
        stages += list(self.notes.values())
        return f"no {self.budget.text} plan: " + "; ".join(stages)


def _describe_path(visit: Visit, closed) -> str:
    """``right at start -> right at table placement 2 ...``: the partial plan that ends at ``visit``."""
    steps = []
    while True:
        node = visit.node
        steps.append(f"{node.holding.name} at {node.state}")
        edge = closed[visit][0]
        if edge.source is None:
            break
        visit = edge.source
    return " -> ".join(reversed(steps))


def plan_manipulation(postures: PostureSearch, T_world_start: np.ndarray, T_world_goal: np.ndarray,
                      strategy: str = "auto", mass: float | None = None, params: GraphParams = GraphParams(),
                      seed: int = 0, motion=None, max_grasp_changes: int | None = None,
                      motion_params: MotionParams = MotionParams()) -> PostureResult:
    """The cheapest plan of ``strategy`` from ``T_world_start`` to ``T_world_goal`` (4, 4); :class:`NoSolution` if none.

    ``strategy``: ``auto`` (any grasp changes, at most ``max_grasp_changes``, default
    ``params.max_grasp_changes``), ``right``/``left``/``both`` (no change) or a sequence of
    grasp changes joined by ``+`` (forced). ``mass`` (kg; default the database's) decides,
    against the robot description's ``payload_kg`` per arm, whether one arm may carry the
    object: heavier objects go with both hands, each within its payload. ``auto`` tries
    one-hand picks first and two-handed picks when they find no plan (or the object is too
    heavy for one arm). ``motion``: a motion planner (``edge(before, after)``) and
    ``motion_params`` its parameters, see :class:`ManipulationGraph`.
    """
    plan = Strategy.parse(strategy, params.max_grasp_changes if max_grasp_changes is None else max_grasp_changes)
    mass = float(postures.mesh.mass if mass is None else mass)
    if not np.isfinite(mass) or mass <= 0:
        raise InputError(f"--mass {mass}: must be a positive number of kilograms")
    payload = float(postures.robot.spec.payload_kg)
    start, goal = postures.set_query(T_world_start, T_world_goal)
    if mass > 2 * payload:
        raise NoSolution(f"stage payload: the object's {mass:g} kg exceed the {2 * payload:g} kg both arms carry "
                         f"together (payload_kg {payload:g} per arm in the robot description)")
    heavy = mass > payload
    if heavy and plan.holding in SIDES:
        raise NoSolution(f"stage payload: the object's {mass:g} kg exceed the {payload:g} kg payload of one arm "
                         f"(payload_kg in the robot description), so --strategy {plan.text} cannot carry it; "
                         "use --strategy both or auto")
    if plan.sequence is None and not heavy:
        # one arm carries this object: a second hand joining to carry along only adds its motions, so auto
        # lets a joining hand take over (a handover) but not carry along; forced sequences may say join
        plan = replace(plan, excluded=(JOIN,))
    if plan.holding is not None:
        attempts = [(plan.holding,)]
    elif heavy:
        attempts = [("both",)]
    else:
        attempts = [SIDES, ("both",)]
    graph = ManipulationGraph(postures, start, goal, plan, mass, params, seed, motion, motion_params)
    if not all(any(len(graph.reach(side, state).grasp) for side in SIDES) for state in (start, goal)):
        raise NoSolution(graph.reason())   # no hand holds the object at one end: no path, whatever the edges
    for picks in attempts:
        result = graph.search(picks)
        if result is not None:
            return result
    reason = graph.reason()
    if heavy:
        reason += f" (the object's {mass:g} kg exceed one arm's {payload:g} kg payload: only two-handed holds count)"
    raise NoSolution(reason)

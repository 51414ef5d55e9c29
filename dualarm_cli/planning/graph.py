"""The manipulation graph (Harada, Sec. III): one arm, handover, put-down-and-regrasp or both arms, by search.

A node is (object state, holding state). Object states: the start, the goal, a handover
pose ``m`` of ``DP`` in the air, a table placement ``p`` (a stable rest of ``DP`` put on
a horizontal fixture face). Holding states: one hand with one grasp, or both hands with a
pair of grasps. Edges:

- *transfer*: the holding hand(s) carry the object from one object state to another with
  the grasp unchanged; weight = joint-space distance of the carrying arm(s) (rad);
- *handover* at a ``DP`` pose, either direction: weight ``handover_cost``;
- *regrasp on the table*: the object rests at a placement, either hand takes it again
  (the same hand with another grasp, or the other hand); weight ``regrasp_cost``;
- *two-handed transfer* from the start to the goal with a pair of grasps whose hands
  keep apart (``DP``'s hand-pair table).

The search is A* from the start to the goal over these edges with an exact or lower-bound
remaining cost, so nodes come off the queue in the order of the cheapest whole plan
through them. Feasibility is lazy: a node exists only where IK and collision say its
posture does (start and goal: :meth:`PostureSearch.survivors`; ``DP`` poses: the offline
reachability tables; table placements: IK run when the search first reaches a table
edge, which it does only when no plan cheaper than ``regrasp_cost`` has been found). A
posture with both arms away from home (handover, two-handed) is collision-checked when the
search takes the edge into it; a failed edge is dropped and the search goes on.
Joint values in radians, poses (4, 4) in metres, masses in kg.
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import InputError, NoSolution
from ..io.robotfile import SIDES
from ..params import GraphParams
from ..poses import transform_points
from .postures import ArmPosture, KeyPosture, PostureResult, PostureSearch, Survivors

STRATEGIES = ("auto", "right", "left", "handover", "place-regrasp", "both")
ONE_HAND = ("right", "left", "handover", "place-regrasp")


@dataclass(frozen=True)
class TablePlacements:
    """Stable rests on horizontal fixture faces: ``T_world_object`` (P, 4, 4), ``rest`` (P,) index into DP's rests.

    ``fixture`` (P,) names the fixture each one stands on.
    """

    T_world_object: np.ndarray
    rest: np.ndarray
    fixture: tuple[str, ...]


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
    T[:, :3, :3] = Rotation.from_rotvec(np.outer(yaw[order], [0.0, 0.0, 1.0])).as_matrix()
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


class ManipulationGraph:
    """The manipulation graph of one query on a :class:`PostureSearch`; :meth:`search` finds the cheapest plan."""

    def __init__(self, postures: PostureSearch, T_world_start: np.ndarray, T_world_goal: np.ndarray,
                 params: GraphParams = GraphParams(), seed: int = 0):
        self.ps = postures
        self.params = params
        self.seed = seed
        self.poses = {"start": T_world_start, "goal": T_world_goal}
        self.handover_cost = postures.params.handover_cost
        self.notes: dict[str, str] = {}
        self.checks = 0
        self._tables: TablePlacements | None = None
        self._table_survivors: dict[str, list[Survivors]] = {}
        self._dp: dict[str, dict] = {}
        self._free: np.ndarray | None = None

    def _pairs_free(self) -> np.ndarray:
        """DP's hand-pair table as bools (N_r, N_l), unpacked once."""
        if self._free is None:
            self._free = self.ps.dp.pairs_free()
        return self._free

    # -- what the nodes need -----------------------------------------------------------------

    def _at(self, side: str, where: str) -> Survivors:
        return self.ps.survivors(side, where)

    @staticmethod
    def _q(s: Survivors, grasp: int) -> np.ndarray | None:
        k = int(np.searchsorted(s.grasp, grasp))
        return s.q[k] if k < len(s.grasp) and s.grasp[k] == grasp else None

    def _dp_rows(self, side: str) -> dict:
        """DP's reachability of ``side`` limited to grasps that survive at the start (as picker) or goal (as placer)."""
        if side in self._dp:
            return self._dp[side]
        reach, dp = self.ps.dp.reach[side], self.ps.dp
        pose_of = np.repeat(np.arange(len(reach.indptr) - 1), np.diff(reach.indptr))
        rows = {}
        for role, where in (("pick", "start"), ("place", "goal")):
            s = self._at(side, where)
            e = np.flatnonzero(np.isin(reach.grasp, s.grasp))
            motion = np.linalg.norm(reach.q[e] - s.q[np.searchsorted(s.grasp, reach.grasp[e])], axis=1)
            rows[role] = dict(entry=e, pose=pose_of[e], grasp=reach.grasp[e], motion=motion)
        pick = rows["pick"]
        by_grasp = np.argsort(pick["grasp"], kind="stable")
        pick["by_grasp"] = by_grasp
        pick["grasp_sorted"] = pick["grasp"][by_grasp]
        place = rows["place"]
        n_poses = len(dp.T_world_object)
        place["starts"] = np.searchsorted(place["pose"], np.arange(n_poses + 1))
        best = np.full(n_poses, np.inf)
        np.minimum.at(best, place["pose"], place["motion"])
        place["best"] = best
        self._dp[side] = rows
        return rows

    def _tables_for(self, sides) -> TablePlacements:
        """The table placements and, per hand, the grasps that survive there (computed once, on first need)."""
        if self._tables is None:
            started = time.perf_counter()
            rng = np.random.default_rng(self.seed)
            self._tables = table_placements(self.ps, self.poses["start"], self.poses["goal"], self.params, rng)
            for p, T in enumerate(self._tables.T_world_object):
                self.ps.add_pose(f"table {p}", T)
            self.ps.clock("table_placements", started)
        tables = self._tables
        for side in sides:
            if side in self._table_survivors:
                continue
            free = self.ps.dp.rest_free[side]
            n = len(self.ps.grasps[side].width)
            wanted = np.union1d(self._at(side, "start").grasp, self._at(side, "goal").grasp)
            subsets = []
            for rest in tables.rest:
                bits = np.unpackbits(free[rest], count=n, bitorder="little").astype(bool)
                subsets.append(wanted[bits[wanted]])
            names = [f"table {p}" for p in range(len(tables.rest))]
            self._table_survivors[side] = self.ps.survivors_many(side, names, subsets) if names else []
        return tables

    # -- the search --------------------------------------------------------------------------

    def search(self, kinds: tuple[str, ...]) -> PostureResult | None:
        """The cheapest path using the edge kinds of ``kinds`` (sides for one arm, ``handover``,
        ``place-regrasp``, ``both``); None if there is none."""
        started = time.perf_counter()
        single = [k for k in kinds if k in SIDES]
        pickers = SIDES if ("handover" in kinds or "place-regrasp" in kinds) else tuple(single)
        heap: list = []
        counter = itertools.count()
        closed: dict = {}

        def push(g, h, node, parent, check=None):
            heapq.heappush(heap, (g + h, next(counter), g, node, parent, check))

        for side in pickers:
            for i in self._at(side, "start").grasp:
                push(0.0, 0.0, ("start", side, int(i)), None)
        if "both" in kinds:
            self._push_pairs(push)
        result = None
        while heap:
            f, _, g, node, parent, check = heapq.heappop(heap)
            if node in closed or (check is not None and not self._check(check)):
                continue
            if node[0] == "expand":
                self._expand_table(node, g, parent, kinds, push)
                closed[node] = (parent, g)
                continue
            closed[node] = (parent, g)
            if node[0] in ("goal", "both_goal"):
                result = self._result(node, closed)
                break
            self._expand(node, g, kinds, single, push)
        self.ps.clock("graph_search", started)
        return result

    def _expand(self, node, g, kinds, single, push) -> None:
        kind = node[0]
        if kind == "start":
            _, a, i = node
            q_a = self._q(self._at(a, "start"), i)
            if a in single:
                q_goal = self._q(self._at(a, "goal"), i)
                if q_goal is not None:
                    push(g + float(np.linalg.norm(q_goal - q_a)), 0.0, ("goal", a, i), node)
            if "handover" in kinds:
                b = _other(a)
                pick, place = self._dp_rows(a)["pick"], self._dp_rows(b)["place"]
                lo, hi = np.searchsorted(pick["grasp_sorted"], [i, i + 1])
                for r in pick["by_grasp"][lo:hi]:
                    h = self.handover_cost + place["best"][pick["pose"][r]]
                    if np.isfinite(h):
                        push(g + float(pick["motion"][r]), float(h), ("dp_in", a, int(r)), node)
            if "place-regrasp" in kinds:
                push(g, self.params.regrasp_cost, ("expand", a, i), node)
        elif kind == "dp_in":
            _, a, r = node
            b = _other(a)
            pick, place = self._dp_rows(a)["pick"], self._dp_rows(b)["place"]
            m, i = pick["pose"][r], pick["grasp"][r]
            rows = np.arange(place["starts"][m], place["starts"][m + 1])
            free = self._pairs_free()
            ok = free[i, place["grasp"][rows]] if a == "right" else free[place["grasp"][rows], i]
            for r2 in rows[ok]:
                push(g + self.handover_cost, float(place["motion"][r2]), ("dp_out", b, int(r2)), node,
                     ("handover", a, r, b, int(r2)))
        elif kind == "dp_out":
            _, b, r2 = node
            place = self._dp_rows(b)["place"]
            push(g + float(place["motion"][r2]), 0.0, ("goal", b, int(place["grasp"][r2])), node)
        elif kind == "table_in":
            _, p, a, i = node
            for b in SIDES:
                there, goal = self._table_survivors[b][p], self._at(b, "goal")
                common, k_t, k_g = np.intersect1d(there.grasp, goal.grasp, assume_unique=True, return_indices=True)
                motion = np.linalg.norm(there.q[k_t] - goal.q[k_g], axis=1)
                for j, cost in zip(common, motion):
                    if (b, int(j)) != (a, i):
                        push(g + self.params.regrasp_cost, float(cost), ("table_out", p, b, int(j)), node)
        elif kind == "table_out":
            _, p, b, j = node
            q_t, q_goal = self._q(self._table_survivors[b][p], j), self._q(self._at(b, "goal"), j)
            push(g + float(np.linalg.norm(q_goal - q_t)), 0.0, ("goal", b, j), node)
        elif kind == "both_start":
            _, i, j, cost = node
            push(g + cost, 0.0, ("both_goal", i, j), node, ("both", "goal", i, j))

    def _expand_table(self, node, g, parent, kinds, push) -> None:
        """The put-down edges of ``start`` node ``parent`` to every table placement its grasp survives at."""
        _, a, i = node
        tables = self._tables_for(SIDES)
        q_a = self._q(self._at(a, "start"), i)
        for p in range(len(tables.rest)):
            q_t = self._q(self._table_survivors[a][p], i)
            if q_t is not None:
                push(g + float(np.linalg.norm(q_t - q_a)), self.params.regrasp_cost, ("table_in", p, a, i), parent)

    def _push_pairs(self, push) -> None:
        """Two-handed picks: right/left grasp pairs that survive at the start and the goal with the hands apart."""
        ends = {}
        for side in SIDES:
            s, t = self._at(side, "start"), self._at(side, "goal")
            common, k_s, k_t = np.intersect1d(s.grasp, t.grasp, assume_unique=True, return_indices=True)
            ends[side] = (common, np.linalg.norm(s.q[k_s] - t.q[k_t], axis=1))
        (g_r, c_r), (g_l, c_l) = ends["right"], ends["left"]
        ok_r, ok_l = np.nonzero(self._pairs_free()[np.ix_(g_r, g_l)])
        self.notes["both"] = (f"two hands: {len(ok_r)} right/left grasp pairs survive at the start and the goal "
                              "with the hands apart")
        for a, b in zip(ok_r, ok_l):
            cost = float(c_r[a] + c_l[b])
            push(0.0, cost, ("both_start", int(g_r[a]), int(g_l[b]), cost), None, ("both", "start", int(g_r[a]), int(g_l[b])))

    def _check(self, check) -> bool:
        """The lazy collision check of an edge into a posture with both arms away from home."""
        if self.checks >= self.params.max_posture_checks:
            self.notes["checks"] = f"gave up after {self.checks} colliding handover or two-handed postures"
            return False
        self.checks += 1
        arms, T, on_fixture = self._check_posture(check)
        return not self.ps.posture_collides(arms, T, object_fixtures=not on_fixture)

    def _check_posture(self, check):
        if check[0] == "handover":
            _, a, r, b, r2 = check
            m = self._dp_rows(a)["pick"]["pose"][r]
            return ({a: self._dp_arm(a, "pick", r), b: self._dp_arm(b, "place", r2)},
                    self.ps.dp.T_world_object[m], False)
        _, where, i, j = check
        return ({"right": ArmPosture(i, self._q(self._at("right", where), i)),
                 "left": ArmPosture(j, self._q(self._at("left", where), j))}, self.poses[where], True)

    def _dp_arm(self, side: str, role: str, row: int) -> ArmPosture:
        rows = self._dp_rows(side)[role]
        return ArmPosture(int(rows["grasp"][row]), self.ps.dp.reach[side].q[rows["entry"][row]])

    # -- the path as postures ------------------------------------------------------------------

    def _result(self, node, closed) -> PostureResult:
        path = [node]
        while closed[path[-1]][0] is not None:
            path.append(closed[path[-1]][0])
        path.reverse()
        cost = closed[node][1]
        start, goal = self.poses["start"], self.poses["goal"]
        postures, strategy = [], path[0][1] if path[0][0] == "start" else "both"
        for n in path:
            kind = n[0]
            if kind in ("start", "goal"):
                side, g = n[1], n[2]
                postures.append(KeyPosture("pick" if kind == "start" else "place", self.poses[kind],
                                           {side: ArmPosture(g, self._q(self._at(side, kind), g))}, resting=True))
            elif kind in ("both_start", "both_goal"):
                where = "start" if kind == "both_start" else "goal"
                arms, _, _ = self._check_posture(("both", where, n[1], n[2]))
                postures.append(KeyPosture("pick" if where == "start" else "place",
                                           start if where == "start" else goal, arms, resting=True))
            elif kind == "dp_out":
                strategy = "handover"
                arms, T, _ = self._check_posture(("handover", path[path.index(n) - 1][1], path[path.index(n) - 1][2],
                                                  n[1], n[2]))
                postures.append(KeyPosture("handover", T, arms, resting=False))
            elif kind in ("table_in", "table_out"):
                strategy = "place-regrasp"
                _, p, side, g = n
                postures.append(KeyPosture("regrasp_place" if kind == "table_in" else "regrasp_pick",
                                           self._tables.T_world_object[p],
                                           {side: ArmPosture(g, self._q(self._table_survivors[side][p], g))},
                                           resting=True))
        return PostureResult(strategy, float(cost), tuple(postures))

    # -- why there is no plan --------------------------------------------------------------

    def reason(self, strategy: str, kinds_tried: list[tuple[str, ...]]) -> str:
        """The failing stages: each grasp filter's counts, then what each strategy's edges ran out of."""
        for where in ("start", "goal"):
            for side in SIDES:
                self._at(side, where)
        stages = self.ps.describe_filters()
        tried = set().union(*kinds_tried)
        for where in ("goal", "start"):
            if not any(len(self._at(s, where).grasp) for s in SIDES):
                stages.insert(0, f"stage {where} grasps: no grasp of either hand is reachable and collision-free "
                                 f"at the {where}")
                break
        for side in SIDES:
            if side in tried:
                common = np.intersect1d(self._at(side, "start").grasp, self._at(side, "goal").grasp)
                stages.append(f"one {side} arm: {len(common)} grasps survive at both poses")
        if "handover" in tried:
            pairs = sum(int(np.isfinite(self._dp_rows(b)["place"]["best"][self._dp_rows(a)["pick"]["pose"]]).sum())
                        for a, b in (("right", "left"), ("left", "right")))
            stages.append(f"handover: {pairs} DP entries of a picking hand meet a placing hand's grasp at the same "
                          f"pose of DP ({len(self.ps.dp.T_world_object)} poses)")
        if "place-regrasp" in tried and self._tables is not None:
            n = len(self._tables.rest)
            counts = {s: sum(len(t.grasp) for t in self._table_survivors.get(s, [])) for s in SIDES}
            stages.append(f"place-regrasp: {n} table placements, right/left grasps surviving there {counts['right']}/"
                          f"{counts['left']}")
        stages += [v for k, v in self.notes.items()]
        return f"no {strategy} plan: " + "; ".join(stages)


def plan_manipulation(postures: PostureSearch, T_world_start: np.ndarray, T_world_goal: np.ndarray,
                      strategy: str = "auto", mass: float | None = None, params: GraphParams = GraphParams(),
                      seed: int = 0) -> PostureResult:
    """The cheapest plan of ``strategy`` from ``T_world_start`` to ``T_world_goal`` (4, 4); :class:`NoSolution` if none.

    ``mass`` (kg; default the database's) decides, against the robot description's
    ``payload_kg`` per arm, whether one arm may carry the object: heavier objects go with
    both hands. ``auto`` searches the one-hand strategies first (one arm, handover,
    put-down-and-regrasp, whichever path is cheapest) and both hands when none exists.
    """
    if strategy not in STRATEGIES:
        raise InputError(f"--strategy {strategy}: must be one of {', '.join(STRATEGIES)}")
    mass = float(postures.mesh.mass if mass is None else mass)
    if not np.isfinite(mass) or mass <= 0:
        raise InputError(f"--mass {mass}: must be a positive number of kilograms")
    payload = float(postures.robot.spec.payload_kg)
    postures.set_query(T_world_start, T_world_goal)
    if mass > 2 * payload:
        raise NoSolution(f"stage payload: the object's {mass:g} kg exceed the {2 * payload:g} kg both arms carry "
                         f"together (payload_kg {payload:g} per arm in the robot description)")
    heavy = mass > payload
    if heavy and strategy not in ("auto", "both"):
        raise NoSolution(f"stage payload: the object's {mass:g} kg exceed the {payload:g} kg payload of one arm "
                         f"(payload_kg in the robot description), so --strategy {strategy} cannot carry it; "
                         "use --strategy both or auto")
    if heavy or strategy == "both":
        attempts = [("both",)]
    elif strategy == "auto":
        attempts = [ONE_HAND, ("both",)]
    else:
        attempts = [(strategy,)]
    graph = ManipulationGraph(postures, T_world_start, T_world_goal, params, seed)
    for kinds in attempts:
        result = graph.search(kinds)
        if result is not None:
            return result
    reason = graph.reason(strategy, attempts)
    if heavy:
        reason += f" (the object's {mass:g} kg exceed one arm's {payload:g} kg payload: only two-handed plans count)"
    raise NoSolution(reason)


def _other(side: str) -> str:
    return SIDES[1 - SIDES.index(side)]

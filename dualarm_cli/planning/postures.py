"""The posture search of Harada's Algorithm 1: pick with one hand, hand over, place with the other.

:class:`PostureSearch` owns what one query needs: the robot, a collision checker with the
scene's fixtures and the object, a :class:`~dualarm_cli.robot.parallel.ParallelIK` pool, the
grasp sets ``DG_r``, ``DG_l`` and the regrasp set ``DP`` of the object database. For a start
and a goal pose of the object it

1. filters each hand's grasps at the start pose by IK (in parallel) and collision (the
   robot against itself and the fixtures, the lying object against every link but the
   holding fingers), and at the goal pose likewise (cached: each filter runs once);
2. for one arm (``right``, ``left``): keeps the grasps that survive at both poses;
3. for a handover (``a`` picks, ``b`` places, both directions): at each pose of ``DP`` takes
   the grasps the offline tables say are reachable there, keeps those that survived at
   the start (hand ``a``) and at the goal (hand ``b``) and whose hands are free of each
   other, orders the pairs by joint motion and checks them for collision in batches, the
   whole robot (both arms against each other) against the fixtures, holding the object.

Postures are returned as :class:`KeyPosture` records; :mod:`.plan` turns them into a plan.
Every non-holding arm stays at its home posture. Joint values in radians, poses (4, 4) in metres.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..db.hdf5 import Database
from ..errors import NoSolution
from ..geometry.support import static_equilibrium
from ..geometry.triangles import resting_contacts
from ..io.robotfile import SIDES
from ..params import IKParams, PickPlaceParams, PlaceParams
from ..poses import transform_points
from ..robot.collision import CollisionChecker, Obstacle
from ..robot.model import Robot
from ..robot.parallel import ParallelIK

STRATEGIES = ("auto", "right", "left", "handover", "place-regrasp", "both")
NOT_YET = ("place-regrasp", "both")


@dataclass(frozen=True)
class ArmPosture:
    """One holding arm: its ``grasp`` index into that hand's grasp set and its joint values ``q`` (7,) rad."""

    grasp: int
    q: np.ndarray


@dataclass(frozen=True)
class KeyPosture:
    """A key posture: the object at ``T_world_object`` held by the arms of ``arms`` (side -> ArmPosture)."""

    name: str
    T_world_object: np.ndarray
    arms: Mapping[str, ArmPosture]


@dataclass(frozen=True)
class PostureResult:
    """The postures of the cheapest plan found, its ``strategy``, its ``cost`` (rad of joint motion)."""

    strategy: str
    cost: float
    postures: tuple[KeyPosture, ...]


@dataclass(frozen=True)
class Survivors:
    """Grasps of one hand that survive IK and collision at one pose: indices ``grasp`` (K,), ascending, and ``q`` (K, 7).

    ``tried`` grasps were solved, ``ik_ok`` of them converged.
    """

    grasp: np.ndarray
    q: np.ndarray
    tried: int
    ik_ok: int


class PostureSearch:
    """Algorithm 1 on one object database in one scene; :meth:`plan` answers one start/goal query."""

    def __init__(self, robot: Robot, obstacles: tuple[Obstacle, ...], db: Database, ik: ParallelIK,
                 params: PickPlaceParams = PickPlaceParams(), seed: int = 0, threads: int = 1):
        self.robot = robot
        self.obstacles = obstacles
        self.grasps = db.grasps
        self.dp = db.regrasp
        self.mesh = db.mesh
        self.ik = ik
        self.params = params
        self.seed = seed
        self.checker = CollisionChecker(robot, obstacles, (db.mesh.vertices, db.mesh.faces), threads=threads)
        self.timing: dict[str, float] = {}
        self._survivors: dict[tuple[str, str], Survivors] = {}
        self._poses: dict[str, np.ndarray] = {}

    def _clock(self, stage: str, started: float) -> None:
        self.timing[stage] = self.timing.get(stage, 0.0) + time.perf_counter() - started

    def plan(self, T_world_start: np.ndarray, T_world_goal: np.ndarray, strategy: str = "auto") -> PostureResult:
        """The cheapest plan of ``strategy`` (auto: of right, left and handover); :class:`NoSolution` if none."""
        if strategy in NOT_YET:
            raise NoSolution(f"strategy {strategy!r} is not implemented yet (it needs the manipulation graph); "
                             "use auto, right, left or handover")
        self._survivors.clear()
        self._poses = {"start": T_world_start, "goal": T_world_goal}
        for where in ("start", "goal"):
            self._object_clear(where)
        self._goal_stable()
        candidates = {"auto": ("right", "left", "handover"), "handover": ("handover",)}.get(strategy, (strategy,))
        attempts = []
        for name in candidates:
            if name == "handover":
                attempts += [self._handover(a, b) for a, b in (("right", "left"), ("left", "right"))]
            else:
                attempts.append(self._one_arm(name))
        found = [result for result, _ in attempts if result is not None]
        reasons = [reason for result, reason in attempts if result is None]
        if not found:
            filters = [self._describe(side, where) for side, where in sorted(self._survivors, key=_filter_order)]
            raise NoSolution(f"no {strategy} plan: " + "; ".join(filters + [r for r in reasons if r]))
        return min(found, key=lambda r: r.cost)

    # -- the object alone ------------------------------------------------------------------

    def _object_clear(self, where: str) -> None:
        """NoSolution if the object at the start or the goal overlaps a fixture."""
        started = time.perf_counter()
        T = self._poses[where]
        mask = np.zeros(len(self.checker.geometry_model.collisionPairs), bool)
        mask[self.checker.object_fixture_pairs] = True
        hit = self.checker.collides_masked(self.robot.q_home[None], mask, T)[0]
        self._clock("object_check", started)
        if hit:
            names = [o.name for o, k in zip(self.obstacles, self.checker.object_fixture_pairs)
                     if self.checker.collides_masked(self.robot.q_home[None], _only(mask, k), T)[0]]
            raise NoSolution(f"the object at the {where} pose overlaps fixture {', '.join(names)}; "
                             f"give a {where} pose clear of the fixtures (plan-place leaves a 0.1 mm gap)")

    def _goal_stable(self, place: PlaceParams = PlaceParams()) -> None:
        """NoSolution unless the fixtures hold the object at the goal in static equilibrium (friction cones)."""
        started = time.perf_counter()
        T = self._poses["goal"]
        supports = [(transform_points(o.T_world_obstacle, o.vertices), o.faces) for o in self.obstacles]
        points, normals = resting_contacts(transform_points(T, self.mesh.vertices), self.mesh.faces, supports,
                                           place.contact_tolerance)
        eq = static_equilibrium(points, normals, transform_points(T, self.mesh.com[None])[0], self.mesh.mass,
                                place.friction, place.friction_edges, force_cap=place.force_cap)
        self._clock("object_check", started)
        if not eq.feasible:
            raise NoSolution(f"the object at the goal pose does not rest stably on the fixtures ({len(points)} "
                             f"contact points within {place.contact_tolerance * 1000:g} mm); give a stable rest, "
                             "for example one that plan-place prints")

    # -- step 1: filter a hand's grasps at the start or goal pose --------------------------

    def survivors(self, side: str, where: str) -> Survivors:
        """The grasps of ``side`` with a collision-free IK solution at the ``where`` pose (cached)."""
        key = (side, where)
        if key in self._survivors:
            return self._survivors[key]
        T_world_object = self._poses[where]
        grasps = self.grasps[side]
        started = time.perf_counter()
        arm = self.robot.arms[side]
        result = self.ik.solve(side, T_world_object @ grasps.T_object_tool,
                               IKParams(restarts=self.params.ik_restarts), seed=self.seed,
                               q_first=self.robot.q_home[arm.q_index])
        self._clock(f"{where}_ik", started)
        started = time.perf_counter()
        ok = np.flatnonzero(result.ok)
        q = self.robot.configuration({side: result.q[ok]}, {side: grasps.width[ok]}, n=len(ok))
        free = ~self.checker.collides(q, T_world_object, holding=(side,), object_fixtures=False)
        self._clock(f"{where}_collision", started)
        survivors = Survivors(grasp=ok[free], q=result.q[ok[free]], tried=len(grasps.width), ik_ok=len(ok))
        self._survivors[key] = survivors
        return survivors

    def _describe(self, side: str, where: str) -> str:
        s = self.survivors(side, where)
        return f"{side} hand at the {where}: {s.ik_ok} of {s.tried} grasps reach by IK, {len(s.grasp)} collision-free"

    # -- step 2: one arm -------------------------------------------------------------------

    def _one_arm(self, side: str) -> tuple[PostureResult | None, str]:
        pick, place = self.survivors(side, "start"), self.survivors(side, "goal")
        common, i, j = np.intersect1d(pick.grasp, place.grasp, assume_unique=True, return_indices=True)
        if not len(common):
            return None, (f"one {side} arm: none of its grasps survives at both poses"
                          if len(pick.grasp) and len(place.grasp) else "")
        cost = np.linalg.norm(pick.q[i] - place.q[j], axis=1)
        k = int(np.argmin(cost))
        g = int(common[k])
        postures = (KeyPosture("pick", self._poses["start"], {side: ArmPosture(g, pick.q[i[k]])}),
                    KeyPosture("place", self._poses["goal"], {side: ArmPosture(g, place.q[j[k]])}))
        return PostureResult(side, float(cost[k]), postures), ""

    # -- step 3: handover ------------------------------------------------------------------

    def _handover(self, a: str, b: str) -> tuple[PostureResult | None, str]:
        """Arm ``a`` picks, hands over at a pose of DP, arm ``b`` places."""
        pick, place = self.survivors(a, "start"), self.survivors(b, "goal")
        label = f"handover {a} to {b}"
        if not len(pick.grasp) or not len(place.grasp):
            return None, ""
        started = time.perf_counter()
        pose, ia, ib, qa, qb, cost = self._handover_candidates(a, b, pick, place)
        self._clock("handover_search", started)
        if not len(cost):
            return None, (f"{label}: no pose of DP ({len(self.dp.T_world_object)}) has a reachable {a} grasp that "
                          f"survived at the start ({len(pick.grasp)}) and a {b} grasp that survived at the goal "
                          f"({len(place.grasp)}) with the hands free of each other")
        started = time.perf_counter()
        order = np.argsort(cost, kind="stable")
        checked = 0
        batch = self.params.handover_batch
        while checked < min(len(order), self.params.max_handover_checks):
            idx = order[checked:checked + batch]
            q = self.robot.configuration({a: qa[idx], b: qb[idx]},
                                         {a: self.grasps[a].width[ia[idx]], b: self.grasps[b].width[ib[idx]]},
                                         n=len(idx))
            collide = self.checker.collides(q, self.dp.T_world_object[pose[idx]], holding=(a, b))
            checked += len(idx)
            if not collide.all():
                k = idx[int(np.argmin(collide))]
                self._clock("handover_collision", started)
                g_a, g_b = int(ia[k]), int(ib[k])
                q_pick = pick.q[np.searchsorted(pick.grasp, g_a)]
                q_place = place.q[np.searchsorted(place.grasp, g_b)]
                T_hand = self.dp.T_world_object[pose[k]]
                postures = (
                    KeyPosture("pick", self._poses["start"], {a: ArmPosture(g_a, q_pick)}),
                    KeyPosture("handover", T_hand, {a: ArmPosture(g_a, qa[k]), b: ArmPosture(g_b, qb[k])}),
                    KeyPosture("place", self._poses["goal"], {b: ArmPosture(g_b, q_place)}))
                return PostureResult("handover", float(cost[k]) + self.params.handover_cost, postures), ""
        self._clock("handover_collision", started)
        return None, (f"{label}: all {checked} cheapest of {len(cost)} handover candidates collide "
                      "(with the fixtures, the object or each other)")

    def _handover_candidates(self, a: str, b: str, pick: Survivors, place: Survivors):
        """Every (DP pose, grasp of a, grasp of b) the tables allow, with both arms' joint values and a cost.

        Returns arrays over candidates: ``pose``, ``grasp_a``, ``grasp_b`` (C,) int, ``q_a``, ``q_b``
        (C, 7) and ``cost`` (C,): joint motion of ``a`` from the pick plus of ``b`` to the place (rad).
        """
        free = self.dp.pairs_free()
        if a == "left":
            free = free.T
        rows = {}
        for side, survivors in ((a, pick), (b, place)):
            reach = self.dp.reach[side]
            keep = np.isin(reach.grasp, survivors.grasp)
            entry = np.flatnonzero(keep)
            pose_of = np.repeat(np.arange(len(reach.indptr) - 1), np.diff(reach.indptr))[entry]
            q_there = survivors.q[np.searchsorted(survivors.grasp, reach.grasp[entry])]
            motion = np.linalg.norm(reach.q[entry] - q_there, axis=1)
            rows[side] = (pose_of, reach.grasp[entry], reach.q[entry], motion)
        pa, ga, qa, ca = rows[a]
        pb, gb, qb, cb = rows[b]
        out = [[] for _ in range(6)]
        starts_b = np.searchsorted(pb, np.arange(len(self.dp.T_world_object) + 1))
        starts_a = np.searchsorted(pa, np.arange(len(self.dp.T_world_object) + 1))
        for m in np.intersect1d(pa, pb):
            sa = slice(starts_a[m], starts_a[m + 1])
            sb = slice(starts_b[m], starts_b[m + 1])
            ok_i, ok_j = np.nonzero(free[np.ix_(ga[sa], gb[sb])])
            if not len(ok_i):
                continue
            i, j = ok_i + sa.start, ok_j + sb.start
            for lst, val in zip(out, (np.full(len(i), m), ga[i], gb[j], qa[i], qb[j], ca[i] + cb[j])):
                lst.append(val)
        if not out[0]:
            return (np.zeros(0, int),) * 3 + (np.zeros((0, 7)),) * 2 + (np.zeros(0),)
        return tuple(np.concatenate(lst) for lst in out)


def _only(mask: np.ndarray, k: int) -> np.ndarray:
    one = np.zeros_like(mask)
    one[k] = True
    return one


def _filter_order(key: tuple[str, str]) -> tuple[int, int]:
    return (("start", "goal").index(key[1]), SIDES.index(key[0]))

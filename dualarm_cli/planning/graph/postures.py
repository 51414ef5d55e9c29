"""The postures of a query (Harada's Algorithm 1, generalized): grasps that survive IK and collision at an object pose.

:class:`PostureSearch` owns what every query of one object database in one scene shares: the
robot, a collision checker with the scene's fixtures and the object, a
:class:`~dualarm_cli.robot.parallel.ParallelIK` pool, the grasp sets ``DG_r``, ``DG_l`` and
the regrasp set ``DP``. For a start and a goal pose of the object
(:meth:`PostureSearch.query`) a :class:`Postures` of that query judges the object alone with
the query's contact model (resting on the fixtures, sinking at most the allowance, or hovering
at the start; the goal a stable rest) and filters each hand's grasps at any object state of
the query (:mod:`.states`: start, goal, table placements) by IK (in parallel) and collision
(the robot against itself and the fixtures, the lying object against every link but the
holding fingers), once per (hand, pose). The graph (:mod:`.search`) searches over these
postures and the offline tables of ``DP`` (Algorithm 1 is its handover path).

Postures are :class:`KeyPosture` records; ``planning.pickplace`` turns them into a plan. Every
non-holding arm stays at its home posture. Joint values in radians, poses (4, 4) in metres.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np

from ...db.hdf5 import Database
from ...errors import NoSolution
from ...geometry.contact import Fixtures, Surface
from ...geometry.rest import Rest
from ...io.robotfile import SIDES
from ...params import ClearanceParams, ContactParams, IKParams, PickPlaceParams
from ...poses import transform_points
from ...robot.clearance import MarginContext
from ...robot.collision import CollisionChecker, Obstacle
from ...robot.hand import FreeHands
from ...robot.model import Robot
from ...robot.parallel import ParallelIK
from .query import QueryClock
from .states import Goal, ObjectState, Start


# a hand holding the object where it rests (the start, the goal, a table placement): its hand near the fixtures
# (postures of their own: each pair keeps its margin; a motion's samples keep margin + eps, docs/clearance.md)
_AT_REST = {side: MarginContext(holding=(side,), near=(side,), motion=False) for side in SIDES}


@dataclass(frozen=True)
class ArmPosture:
    """One holding arm: its ``grasp`` index into that hand's grasp set and its joint values ``q`` (7,) rad."""

    grasp: int
    q: np.ndarray


@dataclass(frozen=True)
class KeyPosture:
    """A key posture: the object at ``T_world_object`` held by the arms of ``arms`` (side -> ArmPosture).

    ``resting``: the object lies on the fixtures at this posture (the start, the goal, a
    put-down), so that the motion into or out of it lowers or lifts it; False in the air (a
    handover at a pose of DP). Non-holding arms are at the robot's home configuration.

    The edge interface (docs/motion.md): two consecutive key postures of a plan are the ends
    of one edge of the manipulation graph; the motion layer's ``MotionPlanner.edge(before,
    after, contact)`` plans what happens between them (arms in ``before`` only release and retreat,
    arms in both carry, arms in ``after`` only approach and grasp), so every kind of edge
    plans its motion through the same call.
    """

    name: str
    T_world_object: np.ndarray
    arms: Mapping[str, ArmPosture]
    resting: bool


@dataclass(frozen=True)
class PostureResult:
    """The postures of the cheapest plan found, its ``strategy``, its ``cost`` (s: estimated or planned durations).

    ``edge_motions``: with a motion planner, the ``EdgeMotion`` of each consecutive pair of
    ``postures`` (``len(postures) - 1``), as the search planned them; empty without one.
    ``finish_motion``: the release and retreat from the last posture when the search planned
    it (a planner with ``finish``), else None; ``start_motion``: the motion from the robot's
    initial posture into the first when the search planned it (a planner with ``start``).
    ``complete``: False when the search stopped early (``--time-limit``, the motion budget)
    with this plan the cheapest found so far; ``lower_bound`` (s) is then what every plan
    costs at least by the search's last bound.
    """

    strategy: str
    cost: float
    postures: tuple[KeyPosture, ...]
    edge_motions: tuple = ()
    finish_motion: object = None
    start_motion: object = None
    complete: bool = True
    lower_bound: float | None = None


@dataclass(frozen=True)
class Survivors:
    """Grasps of one hand that survive IK and collision at one pose: indices ``grasp`` (K,), ascending, and ``q`` (K, 7).

    Of the ``tried`` grasps, ``hand_hit`` put the hand into a fixture (left out before IK:
    :class:`~dualarm_cli.robot.hand.FreeHands`); IK converged for ``ik_ok`` of the others.
    """

    grasp: np.ndarray
    q: np.ndarray
    tried: int
    ik_ok: int
    hand_hit: int = 0


class PostureSearch:
    """What the queries of one object database in one scene share; :meth:`query` starts one start/goal query.

    ``cache``: what depends on the database and the robot only (per-row estimates of DP), kept
    across queries. Nothing of one query is kept here. ``clearance``: the margins every posture
    and motion keeps (docs/clearance.md; `plan-pickplace` passes the scene's), None: contact only.
    """

    def __init__(self, robot: Robot, obstacles: tuple[Obstacle, ...], db: Database, ik: ParallelIK,
                 params: PickPlaceParams = PickPlaceParams(), threads: int = 1,
                 clearance: ClearanceParams | None = None):
        self.robot = robot
        self.obstacles = obstacles
        self.fixtures = Fixtures([Surface(o.name, transform_points(o.T_world_obstacle, o.vertices), o.faces)
                                  for o in obstacles], db.mesh.vertices, db.mesh.faces)
        self.grasps = db.grasps
        self.dp = db.regrasp
        self.mesh = db.mesh
        self.pad_friction = db.pad_friction
        self.ik = ik
        self.params = params
        self.checker = CollisionChecker(robot, obstacles, (db.mesh.vertices, db.mesh.faces), threads=threads,
                                        clearance=clearance)   # the scene's margins (None: contact only)
        self.free_hands = FreeHands(robot, obstacles, threads=threads)
        self.cache: dict = {}
        self.families = {side: g.families() for side, g in self.grasps.items()}

    def query(self, T_world_start: np.ndarray, T_world_goal: np.ndarray, contact: ContactParams = ContactParams(),
              seed: int = 0, clock: QueryClock | None = None) -> Postures:
        """The postures of a new query: the object alone judged at the start and the goal with ``contact``.

        The start may rest on the fixtures (sinking at most the allowance) or hover; the goal
        must rest stably (:meth:`Postures.rest`). NoSolution naming the pose, the fixture and
        the depth otherwise. ``seed`` draws the IK restarts; ``clock`` (default a new one)
        takes the query's timing.
        """
        postures = Postures(self, Start(T_world_start), Goal(T_world_goal), contact, seed,
                            QueryClock() if clock is None else clock)
        for where, must_rest in zip(postures.ends, (False, True)):
            started = time.perf_counter()
            verdict = postures.rest(where.T_world_object, must_rest)
            postures.clock.add("object_check", started)
            if not verdict.ok:
                hint = ("lift it out of the fixture" if verdict.contact.gap < -contact.sink_allowance else
                        "give a stable rest, for example one that plan-place prints")
                raise NoSolution(f"the object at the {where} pose {verdict.reason}; {hint}")
        return postures


class Postures:
    """The grasp filters of one query on ``search`` (:meth:`PostureSearch.query`): its ``start`` and ``goal`` states,
    its ``contact`` model and IK ``seed``, its ``clock``, and the survivors found so far (by hand and state)."""

    def __init__(self, search: PostureSearch, start: Start, goal: Goal, contact: ContactParams, seed: int,
                 clock: QueryClock):
        self.search = search
        self.robot, self.obstacles, self.grasps = search.robot, search.obstacles, search.grasps
        self.dp, self.mesh, self.cache = search.dp, search.mesh, search.cache
        self.start, self.goal = start, goal
        self.ends: tuple[ObjectState, ...] = (start, goal)
        self.contact = contact
        self.seed = seed
        self.clock = clock
        self._survivors: dict[tuple[str, ObjectState], Survivors] = {}
        self._raw: dict[tuple[str, ObjectState], Survivors] = {}
        self._collided: dict[tuple[str, ObjectState], tuple[np.ndarray, np.ndarray]] = {}
        self._hand_hit: dict[tuple[str, ObjectState], tuple[np.ndarray, np.ndarray]] = {}

    def describe_filters(self, states) -> list[str]:
        """The counts of every grasp filter run at ``states`` (the start and the goal), in order."""
        return [self._describe(side, where) for where in states for side in SIDES if (side, where) in self._survivors]

    # -- the object alone ------------------------------------------------------------------

    def rest(self, T_world_object: np.ndarray, must_rest: bool = True) -> Rest:
        """The one test of a resting object (:meth:`dualarm_cli.geometry.contact.Fixtures.judge`) with this
        query's contact parameters: it sinks into no fixture deeper than the allowance and (``must_rest``)
        touches them and rests on the touching set in static equilibrium under gravity (-z)."""
        return self.search.fixtures.judge(T_world_object, self.mesh.com, self.mesh.mass, self.contact, must_rest,
                                          forces=False)

    # -- filter a hand's grasps at an object state --------------------------------------------

    def dp_survivors(self, side: str, index: int) -> Survivors:
        """The grasps of ``side`` reaching pose ``index`` of DP, from DP's offline table (no IK)."""
        grasp, q = self.dp.reach[side].at(index)
        return Survivors(grasp=grasp, q=q, tried=len(grasp), ik_ok=len(grasp))

    def survivors(self, side: str, where: ObjectState) -> Survivors:
        """The grasps of ``side`` with a collision-free IK solution with the object at ``where`` (cached)."""
        return self.survivors_many(side, (where,))[0]

    def survivors_many(self, side: str, wheres, subsets=None) -> list[Survivors]:
        """:meth:`survivors` at several poses in one IK batch; ``subsets[k]`` limits the grasps tried there.

        A grasp the pose's object cannot leave (the object lying on a fixture) is only ever
        held with the object lying, so the lying object is checked against every link but
        the holding fingers and not against the fixtures it touches.

        The deeper grasp is preferred: a grasp is left out where a deeper one of its family
        (the same contacts and hand rotation, contacts nearer the pad centre) survives too and
        also survives at the start and the goal wherever this one does (so that no plan is
        lost). The start and the goal are therefore always filtered together.
        """
        wheres = tuple(wheres)
        extra = tuple(w for w in self.ends if w not in wheres and (side, w) not in self._raw)
        if subsets is None and extra and any(w in self.ends for w in wheres):
            self.survivors_many(side, wheres + extra)
            return [self._survivors[(side, where)] for where in wheres]
        todo = [k for k, where in enumerate(wheres) if (side, where) not in self._survivors]
        if todo:
            grasps = self.grasps[side]
            every = np.arange(len(grasps.width))
            index = [every if subsets is None else np.asarray(subsets[k], dtype=np.int64) for k in todo]
            self._filter(side, [wheres[k] for k in todo], index)
            for k in todo:
                self._survivors[(side, wheres[k])] = self._prefer_deeper(side, wheres[k])
        return [self._survivors[(side, where)] for where in wheres]

    def _filter(self, side: str, wheres: list[ObjectState], index: list[np.ndarray]) -> None:
        """The raw survivors of ``side`` with grasps ``index[n]`` at ``wheres[n]``: the hand alone, IK, the robot."""
        search, grasps = self.search, self.grasps[side]
        T_object = [where.T_world_object for where in wheres]
        tool = np.concatenate([T @ grasps.T_object_tool[g] for T, g in zip(T_object, index)]).reshape(-1, 4, 4)
        stages = [where.stage for where in wheres]
        sizes = [len(g) for g in index]
        grasp_of = np.concatenate(index) if index else np.zeros(0, np.int64)
        pose_of = np.repeat(np.arange(len(wheres)), sizes)
        started = time.perf_counter()
        # the hand alone at each tool pose first: most grasps of a part lying at the start or the goal put the
        # fingers into its support (not solved: most of a query's IK was theirs)
        hit = search.free_hands.hits(side, tool, grasps.width[grasp_of])
        self.clock.share(stages, "collision", started, sizes)
        started = time.perf_counter()
        arm = self.robot.arms[side]
        solve = np.flatnonzero(~hit)
        result = search.ik.solve(side, tool[solve], IKParams(restarts=search.params.ik_restarts), seed=self.seed,
                                 q_first=self.robot.q_home[arm.q_index])
        self.clock.share(stages, "ik", started, sizes)
        started = time.perf_counter()
        ok = solve[result.ok]
        q_ok = result.q[result.ok]
        q = self.robot.configuration({side: q_ok}, {side: grasps.width[grasp_of[ok]]}, n=len(ok))
        T_world = np.array(T_object).reshape(-1, 4, 4)[pose_of[ok]]
        free = ~search.checker.collides(q, T_world, holding=(side,), object_fixtures=False, context=_AT_REST[side])
        self.clock.share(stages, "collision", started, sizes)
        for n, where in enumerate(wheres):
            mine = pose_of[ok] == n
            keep = np.flatnonzero(mine & free)
            order = np.argsort(grasp_of[ok[keep]], kind="stable")
            struck = np.flatnonzero(hit & (pose_of == n))
            self._raw[(side, where)] = Survivors(
                grasp=grasp_of[ok[keep]][order], q=q_ok[keep][order], tried=sizes[n], ik_ok=int(mine.sum()),
                hand_hit=len(struck))
            self._collided[(side, where)] = (q[mine & ~free], T_world[mine & ~free])
            self._hand_hit[(side, where)] = (tool[struck], grasps.width[grasp_of[struck]])

    def _prefer_deeper(self, side: str, where: ObjectState) -> Survivors:
        """The raw survivors at ``where`` less those a deeper grasp of the same family replaces (see
        :meth:`survivors_many`)."""
        raw = self._raw[(side, where)]
        family, depth = self.search.families[side], self.grasps[side].depth
        ends = [set(self._raw[(side, w)].grasp.tolist()) for w in self.ends if (side, w) in self._raw]
        here = set(raw.grasp.tolist())
        members: dict[int, list[int]] = {}
        for g in raw.grasp:
            members.setdefault(int(family[g]), []).append(int(g))
        keep = np.ones(len(raw.grasp), bool)
        for n, g in enumerate(raw.grasp):
            keep[n] = not any(depth[h] > depth[g] and h in here and all(h in e for e in ends if g in e)
                              for h in members[int(family[g])])
        return replace(raw, grasp=raw.grasp[keep], q=raw.q[keep])

    def posture_collides(self, arms: Mapping[str, ArmPosture], T_world_object: np.ndarray,
                         object_fixtures: bool, opening: float = 0.0) -> bool:
        """Whether the robot with these holding arms (the others at home) collides, the object at ``T_world_object``.

        Everything is checked: the robot with itself and the fixtures, the object with every
        link but the holding fingers, and (``object_fixtures``) the object with the fixtures. A
        handover in the air (two arms, ``object_fixtures``) with an ``opening`` (m) is checked
        also with each hand's fingers that much wider than its grasp, the other hand holding: the
        taker's last approach configuration and the giver's once it has let go, each keeping
        ``fingers_object`` from the part and ``hand_hand`` from the other hand along a motion (margin + eps).
        """
        started = time.perf_counter()
        widths = {s: self.grasps[s].width[a.grasp] for s, a in arms.items()}
        q = self.robot.configuration({s: a.q for s, a in arms.items()}, widths, n=1)
        holding = tuple(s for s in SIDES if s in arms)
        resting = not object_fixtures     # a two-handed hold at a rest; else a handover posture in the air
        handover = len(holding) == 2 and not resting
        context = MarginContext(holding=holding, near=holding if resting else (), both_hands=handover, motion=False)
        checker = self.search.checker
        hit = bool(checker.collides(q, T_world_object, holding=holding, object_fixtures=object_fixtures,
                                    context=context)[0])
        for side in holding if handover and opening > 0 and not hit else ():
            other = tuple(s for s in holding if s != side)
            q_open = q.copy()
            width = self.robot.spec.arms[side].gripper.opened(widths[side], opening)
            q_open[:, self.robot.finger_index[side]] = self.robot.finger_values(side, width)
            context = MarginContext(holding=other, taking=(side,), both_hands=True)
            hit = bool(checker.collides(q_open, T_world_object, holding=other, object_fixtures=True,
                                        context=context)[0])
            if hit:
                break
        self.clock.add("posture_collision", started)
        return hit

    def _describe(self, side: str, where: ObjectState) -> str:
        """The counts of the grasp filter of ``side`` at ``where`` and, when some grasps collided, what stopped
        them (``fingers hit fixture table: 141``, the first pair group each collides in, most frequent first)."""
        s = self.survivors(side, where)
        raw = self._raw[(side, where)]
        solved = s.tried - s.hand_hit
        text = f"{side} hand at the {where}: " + (f"{s.hand_hit} of {s.tried} grasps put the hand into a fixture (not solved), "
                                                   f"{s.ik_ok} of the other {solved} reach by IK" if s.hand_hit else
                                                   f"{s.ik_ok} of {s.tried} grasps reach by IK")
        text += f", {len(raw.grasp)} collision-free"
        if len(raw.grasp) > len(s.grasp):
            text += f" ({len(raw.grasp) - len(s.grasp)} of them left for a deeper grasp of the same contacts)"
        q, T = self._collided[(side, where)]
        stopped = []
        checker, free_hands = self.search.checker, self.search.free_hands
        if len(q):
            mask = checker.pair_mask(holding=(side,), object_fixtures=False)
            stopped += checker.stopped_by(q, mask, T, _AT_REST[side])
        T_tool, width = self._hand_hit[(side, where)]
        if len(T_tool):
            stopped += [f"hand hit fixture {free_hands.names[k]}" for k in free_hands.first_hit(side, T_tool, width)]
        if stopped:
            labels, counts = np.unique(stopped, return_counts=True)
            order = np.lexsort((labels, -counts))
            text += "; stopped by " + ", ".join(f"{labels[k] or 'a contact'}: {counts[k]}" for k in order)
        return text

"""The postures of a query: grasps that survive IK and collision at an object pose, and posture checks.

:class:`PostureSearch` owns what one query needs: the robot, a collision checker with the
scene's fixtures and the object, a :class:`~dualarm_cli.robot.parallel.ParallelIK` pool, the
grasp sets ``DG_r``, ``DG_l`` and the regrasp set ``DP`` of the object database. For a
start and a goal pose of the object (:meth:`PostureSearch.set_query`) it judges the object
alone with the one contact model (resting on the fixtures, sinking at most the allowance, or
hovering at the start; the goal a stable rest) and filters each hand's grasps at
any named pose of the query (start, goal, table placements) by IK (in parallel) and
collision (the robot against itself and the fixtures, the lying object against every link
but the holding fingers), once per (hand, pose). :mod:`.graph` searches the manipulation
graph over these postures and the offline tables of ``DP`` (Harada's Algorithm 1 is its
handover path).

Postures are :class:`KeyPosture` records; :mod:`.plan` turns them into a plan. Every
non-holding arm stays at its home posture. Joint values in radians, poses (4, 4) in metres.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..db.hdf5 import Database
from ..errors import NoSolution
from ..geometry.contact import Fixtures, Rest, Surface
from ..io.robotfile import SIDES
from ..params import ContactParams, IKParams, PickPlaceParams
from ..poses import transform_points
from ..robot.collision import CollisionChecker, Obstacle
from ..robot.model import Robot
from ..robot.parallel import ParallelIK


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
    after)`` plans what happens between them (arms in ``before`` only release and retreat,
    arms in both carry, arms in ``after`` only approach and grasp), so every kind of edge
    plans its motion through the same call.
    """

    name: str
    T_world_object: np.ndarray
    arms: Mapping[str, ArmPosture]
    resting: bool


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
    """The postures of one object database in one scene; :meth:`set_query` starts a start/goal query."""

    def __init__(self, robot: Robot, obstacles: tuple[Obstacle, ...], db: Database, ik: ParallelIK,
                 params: PickPlaceParams = PickPlaceParams(), seed: int = 0, threads: int = 1,
                 contact: ContactParams = ContactParams()):
        self.robot = robot
        self.obstacles = obstacles
        self.contact = contact
        self.fixtures = Fixtures([Surface(o.name, transform_points(o.T_world_obstacle, o.vertices), o.faces)
                                  for o in obstacles], db.mesh.vertices, db.mesh.faces)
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

    def clock(self, stage: str, started: float) -> None:
        """Add the seconds since ``started`` to ``timing[stage]``."""
        self.timing[stage] = self.timing.get(stage, 0.0) + time.perf_counter() - started

    def set_query(self, T_world_start: np.ndarray, T_world_goal: np.ndarray) -> None:
        """Start a new query: forget the survivors, judge the object alone at the start and the goal.

        The start may rest on the fixtures (sinking at most the allowance) or hover; the goal
        must rest stably (:meth:`rest`). NoSolution naming the pose, the fixture and the depth otherwise.
        """
        self._survivors.clear()
        self._poses = {"start": T_world_start, "goal": T_world_goal}
        for where, must_rest in (("start", False), ("goal", True)):
            started = time.perf_counter()
            verdict = self.rest(self._poses[where], must_rest)
            self.clock("object_check", started)
            if not verdict.ok:
                hint = ("lift it out of the fixture" if verdict.contact.gap < -self.contact.sink_allowance else
                        "give a stable rest, for example one that plan-place prints")
                raise NoSolution(f"the object at the {where} pose {verdict.reason}; {hint}")

    def add_pose(self, where: str, T_world_object: np.ndarray) -> None:
        """Name another object pose of this query (a table placement) for :meth:`survivors`."""
        self._poses[where] = T_world_object

    def describe_filters(self) -> list[str]:
        """The counts of every grasp filter run at the start and the goal, in order."""
        keys = [k for k in self._survivors if k[1] in ("start", "goal")]
        return [self._describe(side, where) for side, where in sorted(keys, key=_filter_order)]

    # -- the object alone ------------------------------------------------------------------

    def rest(self, T_world_object: np.ndarray, must_rest: bool = True) -> Rest:
        """The one test of a resting object (:meth:`dualarm_cli.geometry.contact.Fixtures.judge`) with this
        query's contact parameters: it sinks into no fixture deeper than the allowance and (``must_rest``)
        touches them and rests on the touching set in static equilibrium under gravity (-z)."""
        return self.fixtures.judge(T_world_object, self.mesh.com, self.mesh.mass, self.contact, must_rest)

    # -- step 1: filter a hand's grasps at the start or goal pose --------------------------

    def survivors(self, side: str, where: str) -> Survivors:
        """The grasps of ``side`` with a collision-free IK solution at the ``where`` pose (cached)."""
        return self.survivors_many(side, (where,))[0]

    def survivors_many(self, side: str, wheres, subsets=None) -> list[Survivors]:
        """:meth:`survivors` at several poses in one IK batch; ``subsets[k]`` limits the grasps tried there.

        A grasp the pose's object cannot leave (the object lying on a fixture) is only ever
        held with the object lying, so the lying object is checked against every link but
        the holding fingers and not against the fixtures it touches.
        """
        todo = [k for k, where in enumerate(wheres) if (side, where) not in self._survivors]
        if todo:
            grasps = self.grasps[side]
            every = np.arange(len(grasps.width))
            index = [every if subsets is None else np.asarray(subsets[k], dtype=np.int64) for k in todo]
            T_object = [self._poses[wheres[k]] for k in todo]
            tool = np.concatenate([T @ grasps.T_object_tool[g] for T, g in zip(T_object, index)]).reshape(-1, 4, 4)
            stage = wheres[todo[0]] if wheres[todo[0]] in ("start", "goal") else "table"
            started = time.perf_counter()
            arm = self.robot.arms[side]
            result = self.ik.solve(side, tool, IKParams(restarts=self.params.ik_restarts), seed=self.seed,
                                   q_first=self.robot.q_home[arm.q_index])
            self.clock(f"{stage}_ik", started)
            started = time.perf_counter()
            grasp_of = np.concatenate(index) if index else np.zeros(0, np.int64)
            pose_of = np.repeat(np.arange(len(todo)), [len(g) for g in index])
            ok = np.flatnonzero(result.ok)
            q = self.robot.configuration({side: result.q[ok]}, {side: grasps.width[grasp_of[ok]]}, n=len(ok))
            T_world = np.array(T_object).reshape(-1, 4, 4)[pose_of[ok]]
            free = ~self.checker.collides(q, T_world, holding=(side,), object_fixtures=False)
            self.clock(f"{stage}_collision", started)
            for n, k in enumerate(todo):
                mine = ok[pose_of[ok] == n]
                keep = mine[free[pose_of[ok] == n]]
                order = np.argsort(grasp_of[keep], kind="stable")
                self._survivors[(side, wheres[k])] = Survivors(
                    grasp=grasp_of[keep][order], q=result.q[keep][order], tried=len(index[n]), ik_ok=len(mine))
        return [self._survivors[(side, where)] for where in wheres]

    def posture_collides(self, arms: Mapping[str, ArmPosture], T_world_object: np.ndarray,
                         object_fixtures: bool) -> bool:
        """Whether the robot with these holding arms (the others at home) collides, the object at ``T_world_object``.

        Everything is checked: the robot with itself and the fixtures, the object with every
        link but the holding fingers, and (``object_fixtures``) the object with the fixtures.
        """
        started = time.perf_counter()
        q = self.robot.configuration({s: a.q for s, a in arms.items()},
                                     {s: self.grasps[s].width[a.grasp] for s, a in arms.items()}, n=1)
        hit = bool(self.checker.collides(q, T_world_object, holding=tuple(arms), object_fixtures=object_fixtures)[0])
        self.clock("posture_collision", started)
        return hit

    def _describe(self, side: str, where: str) -> str:
        s = self.survivors(side, where)
        return f"{side} hand at the {where}: {s.ik_ok} of {s.tried} grasps reach by IK, {len(s.grasp)} collision-free"

def _filter_order(key: tuple[str, str]) -> tuple[int, int]:
    return (("start", "goal").index(key[1]), SIDES.index(key[0]))

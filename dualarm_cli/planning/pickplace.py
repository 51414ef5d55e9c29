"""`plan-pickplace`: load the scene and the object database once, then answer queries on the manipulation graph.

:class:`PickPlaceSession` holds what every query of one object database in one scene shares
(the scene, the robot and its collision model, the database, the IK pool, the posture
search) and answers one query at a time with :meth:`PickPlaceSession.plan`; a batch
(``--queries``) runs many on one session. :func:`plan_pickplace` is one query on a session of
its own.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Sequence

import numpy as np

from ..db.hdf5 import read_database
from ..errors import InputError, NoSolution
from ..io.robotfile import load_robot_spec
from ..io.scene import load_scene
from ..params import ContactParams, GraphParams, PickPlaceParams
from ..robot.collision import scene_obstacles
from ..robot.model import Robot, load_robot
from ..robot.parallel import ParallelIK
from .goals import Goal
from .graph import STRATEGIES, plan_manipulation
from .plan import Holding, ObjectRef, Plan, RobotRef, Step
from .postures import PostureResult, PostureSearch


class PickPlaceSession:
    """The scene, robot, object database, IK pool and posture search, loaded once for many queries.

    ``workers`` IK processes (0: one per core). Use it in a ``with`` block (or call
    :meth:`close`) so the IK pool stops. :class:`InputError` for a bad input (a database
    built for another robot than the scene's).
    """

    def __init__(self, object_db: Path | str, scene_file: Path | str, workers: int = 0,
                 params: PickPlaceParams = PickPlaceParams(), graph_params: GraphParams = GraphParams()):
        started = time.perf_counter()
        self.graph_params = graph_params
        self.scene = load_scene(scene_file)
        self.spec = load_robot_spec(self.scene.robot)
        self.db = read_database(object_db, "object", robot=self.spec)
        self.robot = load_robot(self.spec)  # once: the IK pool's workers inherit its arm chains
        self.ik = ParallelIK(self.spec, int(workers) or None, self.robot)
        try:
            self.search = PostureSearch(self.robot, scene_obstacles(self.scene), self.db, self.ik, params)
        except BaseException:
            self.ik.close()
            raise
        self.setup_s = time.perf_counter() - started

    def plan(self, T_world_start: np.ndarray, goals: np.ndarray | Goal | Sequence[Goal | np.ndarray],
             strategy: str = "auto", mass: float | None = None, seed: int = 0) -> Plan:
        """The plan from ``T_world_start`` (4, 4) to the first feasible goal candidate of ``goals``, in order.

        ``goals``: one pose (4, 4), poses (K, 4, 4) or :class:`Goal` records (their
        ``contact`` travels with them); the plan's ``goal_index`` says which one was planned
        to. ``mass`` (kg) overrides the database's for the payload decision. The answer
        depends only on the query and ``seed``, not on the queries answered before it.
        :class:`NoSolution` when no candidate has a plan (the reason gives each candidate's
        failing stage); ``timing_s.total`` is this query's time (``setup`` is the session's).
        """
        check_query(strategy, mass)
        goals = as_goals(goals)
        started = time.perf_counter()
        search = self.search
        search.seed, search.timing = seed, {"setup": self.setup_s}
        failures = []
        for index, goal in enumerate(goals):
            planning = time.perf_counter()
            # the goal (and the start, the table placements) judged with what plan-place judged it with
            search.contact = goal.contact or ContactParams()
            try:
                result = plan_manipulation(search, T_world_start, goal.T_world_object, strategy, mass,
                                           self.graph_params, seed)
            except NoSolution as exc:
                failures.append(exc.reason)
                continue
            finally:
                search.clock("planning", planning)
            steps = plan_steps(self.robot, self.db.grasps, result)
            search.clock("total", started)
            part = ObjectRef(mesh=Path(str(self.db.attrs["mesh_path"])), scale=float(self.db.attrs["mesh_scale"]),
                             mass=float(self.db.mesh.mass if mass is None else mass),
                             com=np.asarray(self.db.mesh.com, dtype=float))
            return Plan(strategy=result.strategy, robot=RobotRef.from_spec(self.spec), object=part,
                        fixtures=self.scene.fixtures, T_world_start=T_world_start,
                        T_world_goal=goal.T_world_object, steps=steps, timing_s=dict(search.timing),
                        goal_index=index, contact=search.contact)
        if len(failures) == 1:
            raise NoSolution(failures[0])
        raise NoSolution(f"none of the {len(failures)} goal candidates has a plan: "
                         + "; ".join(f"goal {k}: {reason}" for k, reason in enumerate(failures)))

    def close(self) -> None:
        """Stop the IK pool (idempotent)."""
        self.ik.close()

    def __enter__(self) -> PickPlaceSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def check_query(strategy: str, mass: float | None) -> None:
    """InputError for an unknown strategy or a mass that is not a positive number (kg)."""
    if strategy not in STRATEGIES:
        raise InputError(f"--strategy {strategy}: must be one of {', '.join(STRATEGIES)}")
    if mass is not None and not (np.isfinite(mass) and mass > 0):
        raise InputError(f"--mass {mass}: must be a positive number of kilograms")


def as_goals(goals) -> tuple[Goal, ...]:
    """Goal candidates from one pose (4, 4), poses (K, 4, 4), or a sequence of poses and :class:`Goal` records."""
    if isinstance(goals, Goal):
        return (goals,)
    if isinstance(goals, np.ndarray):
        return tuple(Goal(T) for T in goals.reshape(-1, 4, 4))
    out = tuple(g if isinstance(g, Goal) else Goal(np.asarray(g, dtype=float)) for g in goals)
    if not out:
        raise InputError("--goal: no goal candidate; give a pose, or - to read plan-place's lines")
    return out


def plan_pickplace(object_db: Path | str, scene_file: Path | str, T_world_start: np.ndarray,
                   T_world_goal: np.ndarray | Goal | Sequence[Goal | np.ndarray], strategy: str = "auto",
                   workers: int = 0, seed: int = 0, params: PickPlaceParams = PickPlaceParams(),
                   mass: float | None = None, graph_params: GraphParams = GraphParams()) -> Plan:
    """The plan that moves the object from ``T_world_start`` to ``T_world_goal`` (4, 4), m, or the first feasible
    of several goal candidates: one query on a :class:`PickPlaceSession` of its own.

    ``timing_s.total`` includes the set-up. :class:`InputError` for a bad input,
    :class:`NoSolution` when the databases hold no feasible plan.
    """
    check_query(strategy, mass)  # before the set-up: a mistyped flag costs no IK pool
    with PickPlaceSession(object_db, scene_file, workers, params, graph_params) as session:
        plan = session.plan(T_world_start, T_world_goal, strategy, mass, seed)
    return replace(plan, timing_s={**plan.timing_s, "total": plan.timing_s["total"] + session.setup_s})


def plan_steps(robot: Robot, grasps, result: PostureResult) -> tuple[Step, ...]:
    """The plan's steps of the postures found: full configurations (non-holding arms at home), grasps, widths."""
    names = robot.joint_names()
    steps = []
    for posture in result.postures:
        q_arm = {side: arm.q for side, arm in posture.arms.items()}
        width = {side: float(grasps[side].width[arm.grasp]) for side, arm in posture.arms.items()}
        q = robot.configuration(q_arm, width, n=1)[0]
        holding = {side: Holding(grasps[side].T_object_tool[arm.grasp], width[side])
                   for side, arm in posture.arms.items()}
        steps.append(Step(posture.name, posture.T_world_object, holding, dict(zip(names, q.tolist()))))
    return tuple(steps)

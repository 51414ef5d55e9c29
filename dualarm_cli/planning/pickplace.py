"""`plan-pickplace`: load the scene and the object database, search the manipulation graph, assemble the plan."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Mapping

import numpy as np

from ..db.hdf5 import read_database
from ..errors import InputError, NoSolution
from ..io.robotfile import load_robot_spec
from ..io.scene import load_scene
from ..motion.planner import MotionPlanner
from ..motion.records import Motion, MotionFailure, join
from ..params import GraphParams, MotionParams, PickPlaceParams
from ..robot.collision import scene_obstacles
from ..robot.model import Robot, load_robot
from ..robot.parallel import ParallelIK
from .plan import Holding, ObjectRef, Plan, RobotRef, Step
from .graph import STRATEGIES, plan_manipulation
from .postures import PostureResult, PostureSearch


def plan_pickplace(object_db: Path | str, scene_file: Path | str, T_world_start: np.ndarray,
                   T_world_goal: np.ndarray, strategy: str = "auto", workers: int = 0, seed: int = 0,
                   params: PickPlaceParams = PickPlaceParams(), mass: float | None = None,
                   graph_params: GraphParams = GraphParams(), initial_q: Mapping[str, float] | None = None,
                   postures_only: bool = False, motion_params: MotionParams = MotionParams()) -> Plan:
    """The plan that moves the object from ``T_world_start`` to ``T_world_goal`` (4, 4), m.

    ``workers`` IK processes (0: one per core); ``mass`` (kg) overrides the database's for
    the payload decision and goes into the plan. Unless ``postures_only``, the plan carries
    the motion that executes it from ``initial_q`` (joint values by name, rad; the others
    at home). :class:`InputError` for a bad input (a database built for another robot than
    the scene's, an unknown joint), :class:`NoSolution` when the databases hold no feasible
    plan, :class:`~dualarm_cli.motion.records.MotionFailure` (a NoSolution) when a motion
    stage fails.
    """
    if strategy not in STRATEGIES:
        raise InputError(f"--strategy {strategy}: must be one of {', '.join(STRATEGIES)}")
    if mass is not None and not (np.isfinite(mass) and mass > 0):
        raise InputError(f"--mass {mass}: must be a positive number of kilograms")
    started = time.perf_counter()
    scene = load_scene(scene_file)
    spec = load_robot_spec(scene.robot)
    db = read_database(object_db, "object", robot=spec)
    # the pool first: its workers load the robot while this process loads the rest
    with ParallelIK(spec, int(workers) or None) as ik:
        robot = load_robot(spec)
        q_initial = configuration_by_name(robot, initial_q or {}, "--initial-q")
        search = PostureSearch(robot, scene_obstacles(scene), db, ik, params, seed=seed)
        search.timing["setup"] = time.perf_counter() - started
        planning = time.perf_counter()
        result = plan_manipulation(search, T_world_start, T_world_goal, strategy, mass, graph_params, seed)
        search.timing["planning"] = time.perf_counter() - planning
        motion = None
        if not postures_only:
            started_motion = time.perf_counter()
            planner = MotionPlanner(robot, search.checker, db.grasps, motion_params, seed)
            result, motion = motion_with_fallback(planner, search, q_initial, result, T_world_start, T_world_goal, strategy,
                                          mass, graph_params, seed)
            search.timing["motion"] = time.perf_counter() - started_motion
    steps = plan_steps(robot, db.grasps, result)
    search.timing["total"] = time.perf_counter() - started
    part = ObjectRef(mesh=Path(str(db.attrs["mesh_path"])), scale=float(db.attrs["mesh_scale"]),
                     mass=float(db.mesh.mass if mass is None else mass), com=np.asarray(db.mesh.com, dtype=float))
    return Plan(strategy=result.strategy, robot=RobotRef.from_spec(spec), object=part, fixtures=scene.fixtures,
                T_world_start=T_world_start, T_world_goal=T_world_goal, steps=steps, timing_s=dict(search.timing),
                motion=motion)


def motion_with_fallback(planner, search, q_initial, result, T_world_start, T_world_goal, strategy, mass, graph_params, seed):
    """The motion of the graph's posture path; under ``auto``, when a stage fails, the other strategies' paths.

    A stopgap until the graph plans motions on the edges its search takes (docs/motion.md):
    the search cannot yet drop the one edge whose motion fails, so another strategy's
    cheapest path is tried instead, and the first failure is raised if none has a motion.
    """
    try:
        return result, plan_motion_of(planner, q_initial, result.postures)
    except MotionFailure as first:
        if strategy != "auto":
            raise
        for other in (s for s in STRATEGIES if s not in ("auto", result.strategy)):
            try:
                alternative = plan_manipulation(search, T_world_start, T_world_goal, other, mass, graph_params, seed)
                return alternative, plan_motion_of(planner, q_initial, alternative.postures)
            except NoSolution:
                continue
        raise first


def plan_motion_of(planner: MotionPlanner, q_initial: np.ndarray, postures) -> Motion:
    """The motion through a posture path: from ``q_initial`` (nq,) into the first posture, every edge, the retreat.

    Until the graph plans motions on its edges itself, this plans the path it returns; a
    failing stage raises :class:`~dualarm_cli.motion.records.MotionFailure` naming it.
    """
    motions = [planner.start(q_initial, postures[0])]
    motions += [planner.edge(a, b) for a, b in zip(postures, postures[1:])]
    motions.append(planner.finish(postures[-1]))
    return Motion(tuple(planner.robot.joint_names()), join(motions))


def configuration_by_name(robot: Robot, values: Mapping[str, float], what: str) -> np.ndarray:
    """The full configuration (nq,) of joint values by name (the others at home); :class:`InputError` names a bad one."""
    if not isinstance(values, Mapping):
        raise InputError(f"{what}: expected a JSON object of joint values by name, e.g. {{\"right_s0\": 0.1}}")
    names = robot.joint_names()
    q = robot.q_home.copy()
    for name, value in values.items():
        if name not in names:
            raise InputError(f"{what}: {name!r} is not a joint of {robot.spec.name}; its joints are {', '.join(names)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise InputError(f"{what}: {name} = {value!r} is not a finite number (rad, or m for fingers)")
        k = names.index(name)
        lo, hi = robot.model.lowerPositionLimit[k], robot.model.upperPositionLimit[k]
        if not lo <= value <= hi:
            raise InputError(f"{what}: {name} = {value:g} is outside its limits [{lo:g}, {hi:g}]")
        q[k] = float(value)
    return q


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

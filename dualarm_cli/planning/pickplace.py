"""`plan-pickplace`: load the scene and the object database, search the manipulation graph, assemble the plan."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..db.hdf5 import read_database
from ..errors import InputError
from ..io.robotfile import load_robot_spec
from ..io.scene import load_scene
from ..params import ContactParams, GraphParams, PickPlaceParams, check_contact_params
from ..robot.collision import scene_obstacles
from ..robot.model import Robot, load_robot
from ..robot.parallel import ParallelIK
from .plan import Holding, ObjectRef, Plan, RobotRef, Step
from .graph import STRATEGIES, plan_manipulation
from .postures import PostureResult, PostureSearch


def plan_pickplace(object_db: Path | str, scene_file: Path | str, T_world_start: np.ndarray,
                   T_world_goal: np.ndarray, strategy: str = "auto", workers: int = 0, seed: int = 0,
                   params: PickPlaceParams = PickPlaceParams(), mass: float | None = None,
                   graph_params: GraphParams = GraphParams(), contact: ContactParams = ContactParams()) -> Plan:
    """The plan that moves the object from ``T_world_start`` to ``T_world_goal`` (4, 4), m.

    ``workers`` IK processes (0: one per core); ``mass`` (kg) overrides the database's for
    the payload decision and goes into the plan; ``contact`` (friction, sink allowance, touching
    band: those the goal was judged with by plan-place) judges the start, the goal and the table
    placements, and goes into the plan. :class:`InputError` for a bad input (a
    database built for another robot than the scene's), :class:`NoSolution` when the
    databases hold no feasible plan.
    """
    if strategy not in STRATEGIES:
        raise InputError(f"--strategy {strategy}: must be one of {', '.join(STRATEGIES)}")
    if mass is not None and not (np.isfinite(mass) and mass > 0):
        raise InputError(f"--mass {mass}: must be a positive number of kilograms")
    check_contact_params(contact, "contact_params")
    started = time.perf_counter()
    scene = load_scene(scene_file)
    spec = load_robot_spec(scene.robot)
    db = read_database(object_db, "object", robot=spec)
    # the pool first: its workers load the robot while this process loads the rest
    with ParallelIK(spec, int(workers) or None) as ik:
        robot = load_robot(spec)
        search = PostureSearch(robot, scene_obstacles(scene), db, ik, params, seed=seed, contact=contact)
        search.timing["setup"] = time.perf_counter() - started
        planning = time.perf_counter()
        result = plan_manipulation(search, T_world_start, T_world_goal, strategy, mass, graph_params, seed)
        search.timing["planning"] = time.perf_counter() - planning
    steps = plan_steps(robot, db.grasps, result)
    search.timing["total"] = time.perf_counter() - started
    part = ObjectRef(mesh=Path(str(db.attrs["mesh_path"])), scale=float(db.attrs["mesh_scale"]),
                     mass=float(db.mesh.mass if mass is None else mass), com=np.asarray(db.mesh.com, dtype=float))
    return Plan(strategy=result.strategy, robot=RobotRef.from_spec(spec), object=part, fixtures=scene.fixtures,
                T_world_start=T_world_start, T_world_goal=T_world_goal, steps=steps, timing_s=dict(search.timing),
                contact=contact)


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

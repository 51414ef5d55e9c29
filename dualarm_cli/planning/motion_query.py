"""`dualarm plan-motion`: a collision-free, timed transit between two whole configurations of the robot."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from ..contract.plan import MotionAnswer, RobotRef
from ..errors import InputError
from ..io.robotfile import SIDES, load_robot_spec
from ..io.scene import load_scene
from ..motion.planner import MotionPlanner
from ..motion.records import Motion
from ..params import MotionParams
from ..robot.collision import CollisionChecker, scene_obstacles
from ..robot.model import load_robot
from .pickplace import configuration_by_name

ARM_CHOICES = ("right", "left", "both")


def plan_motion(scene_file: Path | str, start_q: Mapping[str, float], goal_q: Mapping[str, float],
                arms: str | None = None, time_limit: float | None = None, seed: int = 0,
                params: MotionParams = MotionParams()) -> MotionAnswer:
    """The motion from ``start_q`` to ``goal_q`` (joint values by name; the goal's unnamed joints keep the start's).

    ``arms``: the arms that may move (``right``, ``left``, ``both``; default: those whose
    joints differ); joints outside those arms (a head) move when the goal changes them.
    :class:`InputError` for an unknown joint, a value outside its limits, a goal that
    moves an arm not allowed to move or a start or goal in collision;
    :class:`~dualarm_cli.motion.records.MotionFailure` (exit 1) when OMPL finds no path
    within ``time_limit`` seconds (default ``params.time_limit``).
    """
    if arms is not None and arms not in ARM_CHOICES:
        raise InputError(f"--arms {arms}: must be one of {', '.join(ARM_CHOICES)}")
    time_limit = params.time_limit if time_limit is None else float(time_limit)
    if not (np.isfinite(time_limit) and time_limit > 0):
        raise InputError(f"--time-limit {time_limit}: must be a positive number of seconds")
    scene = load_scene(scene_file)
    spec = load_robot_spec(scene.robot)
    robot = load_robot(spec)
    q_start = configuration_by_name(robot, start_q, "--start-q")
    q_goal = configuration_by_name(robot, {**dict(zip(robot.joint_names(), q_start)), **goal_q}, "--goal-q")
    hands = {s: np.concatenate([robot.arms[s].q_index, robot.finger_index[s]]) for s in SIDES}
    differs = np.abs(q_goal - q_start) > 0
    moving = [s for s in SIDES if differs[hands[s]].any()]
    allowed = list(SIDES) if arms == "both" else [arms] if arms else moving
    names = robot.joint_names()
    for s in SIDES:
        if s not in allowed and differs[hands[s]].any():
            bad = [names[k] for k in hands[s] if differs[k]]
            raise InputError(f"--goal-q moves {', '.join(bad)} of the {s} arm, which --arms {arms} keeps still; "
                             f"give --arms {s if arms is None else 'both'} or leave those joints out")
    in_arms = np.concatenate([hands[s] for s in SIDES])
    active = np.union1d(np.concatenate([hands[s] for s in allowed] or [np.zeros(0, int)]),
                        np.setdiff1d(np.flatnonzero(differs), in_arms)).astype(int)
    obstacles = scene_obstacles(scene)
    contact = CollisionChecker(robot, obstacles, screen=False)   # contact only, ends alone: no sphere screen to set up
    checker = CollisionChecker(robot, obstacles, clearance=scene.clearance)
    for what, q in (("--start-q", q_start), ("--goal-q", q_goal)):
        if contact.collides(q[None])[0]:
            label = contact.stopped_by(q[None], contact.pair_mask())[0]
            raise InputError(f"{what}: the configuration is in collision ({label}); give a collision-free one")
    planner = MotionPlanner(robot, checker, None, params, seed)
    if not differs.any():
        raise InputError("--goal-q equals --start-q: there is no motion to plan")
    motion = planner.transit(q_start, q_goal, active, time_limit, tuple(allowed))
    return MotionAnswer(RobotRef.from_spec(spec), scene.fixtures, Motion(tuple(names), motion.segments),
                        scene.clearance.margins())

"""The replay's inputs: a plan with a motion (the contract's reader), its robot, and the user's scene, which must be
the plan's (same robot, same fixtures at the same poses); anything else exits 2 naming it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..contract.plan import Plan, read_plan_file
from ..errors import InputError
from ..io.robotfile import load_robot_spec
from ..io.scene import fixture_differences, load_scene
from ..robot.model import Robot, load_robot

SAME_POSE = 1e-6   # m and rad: a fixture where the scene has it


@dataclass(frozen=True)
class Replay:
    """What one replay needs: the plan, its robot, the motion's rows in the robot's joint order per segment."""

    plan: Plan
    robot: Robot
    rows: list[tuple[np.ndarray, np.ndarray]]   # per segment: t (K,), q (K, nq) in robot.joint_names() order


def read_replay(plan_file: Path | str, scene_file: Path | str) -> Replay:
    """Read and check the plan and the scene; :class:`InputError` naming the input that is not right."""
    plan = read_plan_file(plan_file)
    where = "plan" if str(plan_file) == "-" else f"plan file {Path(plan_file).resolve()}"
    if plan.motion is None or not plan.motion.segments:
        raise InputError(f"{where}: it has no motion to replay; plan it without --postures-only")
    scene = load_scene(scene_file)
    problems = scene_differences(plan, scene)
    if problems:
        raise InputError(f"--scene {scene.path}: not the plan's scene ({'; '.join(problems)}); give the scene the "
                         "plan was made in")
    robot = load_robot(load_robot_spec(str(plan.robot.description)))
    names = robot.joint_names()
    if sorted(plan.motion.joint_names) != sorted(names):
        raise InputError(f"{where}: motion.joint_names are not the joints of {plan.robot.description}")
    order = np.array([plan.motion.joint_names.index(n) for n in names])
    rows = [(np.asarray(s.t, float), np.asarray(s.q, float)[:, order]) for s in plan.motion.segments]
    return Replay(plan=plan, robot=robot, rows=rows)


def scene_differences(plan: Plan, scene) -> list[str]:
    """What differs between the plan's cell and ``scene``'s: robot, fixtures, their meshes, scales and poses."""
    problems = []
    scene_robot = load_robot_spec(scene.robot)
    if scene_robot.path != Path(plan.robot.description).resolve():
        problems.append(f"its robot is {scene_robot.path}, the plan's {plan.robot.description}")
    problems += fixture_differences(plan.fixtures, scene, SAME_POSE, "plan")
    return problems

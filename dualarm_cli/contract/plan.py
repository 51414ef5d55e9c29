"""The plan of ``plan-pickplace`` and the answer of ``plan-motion``, and their JSON form (docs/contract.md,
"dualarm plan-pickplace", "dualarm plan-motion").

A :class:`Plan` names everything needed to rebuild the scene without the databases:
the robot's description and URDF/SRDF, the object's mesh, the fixtures (all absolute
paths), then the key postures (:class:`Step`) in order. :meth:`Plan.to_json` writes the
contract's layout; :func:`plan_from_json` reads it back and raises :class:`InputError`
naming the malformed field. Poses are ``(4, 4)`` arrays in metres; joint values are
radians (revolute) or metres (prismatic fingers).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import InputError
from ..io.jsonfile import read_json_file
from ..io.robotfile import SIDES, RobotSpec
from ..io.scene import Fixture
from ..motion.records import Grip, Motion
from ..params import ContactParams
from ..poses import pose_from_json, pose_to_json
from .contact import contact_from_json, contact_to_json
from .fields import abs_path, array, finite, flag, get, joint_map, numbers, positive, string, table, whole
from .motion import (holding_from_json, holding_to_json, margins_from_json, margins_to_json, motion_from_json,
                     motion_to_json)


@dataclass(frozen=True)
class Step:
    """A key posture: the object at ``T_world_object`` (4, 4), held by the arms in ``holding`` (side -> grip).

    ``q`` maps every non-fixed joint of the URDF to its value (a complete robot configuration).
    """

    name: str
    T_world_object: np.ndarray
    holding: Mapping[str, Grip]
    q: Mapping[str, float]


@dataclass(frozen=True)
class RobotRef:
    """The robot a plan was made for: its description file (``robots/NAME.toml``) and what it resolves to."""

    name: str
    description: Path
    urdf: Path
    srdf: Path
    package_dirs: tuple[Path, ...]
    tool_frames: Mapping[str, str]

    @classmethod
    def from_spec(cls, spec: RobotSpec) -> RobotRef:
        return cls(name=spec.name, description=spec.path, urdf=spec.urdf, srdf=spec.srdf,
                   package_dirs=spec.package_dirs, tool_frames={s: spec.arms[s].tool_frame for s in SIDES})


@dataclass(frozen=True)
class ObjectRef:
    """The manipulated object: its source ``mesh`` times ``scale``, ``mass`` (kg), ``com`` (3,) in the object frame (m)."""

    mesh: Path
    scale: float
    mass: float
    com: np.ndarray


@dataclass(frozen=True)
class Plan:
    """A pick-and-place plan; ``steps`` in order, the first at ``T_world_start``, the last at ``T_world_goal``.

    ``timing_s`` maps stage names to seconds (``total`` among them). ``goal_index``: which of
    the query's goal candidates (in the order given) the plan places the object at;
    ``cost_s`` is the manipulation graph's weight of the plan (its estimated or planned duration, s);
    ``contact``: the contact parameters the start, the goal and the table placements were judged with;
    ``motion`` executes the steps (None with ``--postures-only``) from ``initial_q``, the
    configuration the query asked for (every joint by name: ``--initial-q``, the rest at home).
    ``complete``: False when the search stopped at the time limit (or its motion budget) with this
    plan the cheapest found so far, ``lower_bound_s`` then what every plan costs at least (s).
    """

    strategy: str
    robot: RobotRef
    object: ObjectRef
    fixtures: tuple[Fixture, ...]
    T_world_start: np.ndarray
    T_world_goal: np.ndarray
    steps: tuple[Step, ...]
    timing_s: Mapping[str, float]
    goal_index: int = 0
    cost_s: float | None = None
    motion: Motion | None = None
    initial_q: Mapping[str, float] | None = None
    contact: ContactParams = ContactParams()
    complete: bool = True
    lower_bound_s: float | None = None
    margins: Mapping[str, float] | None = None

    def to_json(self) -> dict:
        """The contract's JSON object (``status`` ``ok``), floats as plain Python numbers."""
        out = {
            "status": "ok",
            "strategy": self.strategy,
            "robot": _robot_json(self.robot),
            "object": {"mesh": str(self.object.mesh), "scale": float(self.object.scale),
                       "mass": float(self.object.mass), "com": [float(v) for v in self.object.com]},
            "scene": _scene_json(self.fixtures),
            "start": pose_to_json(self.T_world_start),
            "goal": pose_to_json(self.T_world_goal),
            "goal_index": int(self.goal_index),
            "steps": [_step_json(step) for step in self.steps],
            "contact_params": contact_to_json(self.contact),
        }
        if self.margins is not None:
            out["margins"] = margins_to_json(self.margins)
        if self.motion is not None:
            out["motion"] = motion_to_json(self.motion)
        if self.initial_q is not None:
            out["initial_q"] = {name: float(v) for name, v in self.initial_q.items()}
        out["timing_s"] = {k: round(float(v), 6) for k, v in self.timing_s.items()}
        if self.cost_s is not None:
            out["cost_s"] = round(float(self.cost_s), 6)
        if not self.complete:      # only on a plan cut short: every other plan's bytes are as before
            out["complete"] = False
            if self.lower_bound_s is not None:
                out["lower_bound_s"] = round(float(self.lower_bound_s), 6)
        return out


@dataclass(frozen=True)
class MotionAnswer:
    """The answer of ``dualarm plan-motion``: the robot, the scene's fixtures and the motion."""

    robot: RobotRef
    fixtures: tuple[Fixture, ...]
    motion: Motion
    margins: Mapping[str, float] | None = None

    def to_json(self) -> dict:
        out = {"status": "ok", "robot": _robot_json(self.robot), "scene": _scene_json(self.fixtures)}
        if self.margins is not None:
            out["margins"] = margins_to_json(self.margins)
        out["motion"] = motion_to_json(self.motion)
        return out


def _robot_json(robot: RobotRef) -> dict:
    return {"name": robot.name, "description": str(robot.description), "urdf": str(robot.urdf),
            "srdf": str(robot.srdf), "package_dirs": [str(p) for p in robot.package_dirs],
            "tool_frames": {s: robot.tool_frames[s] for s in SIDES}}


def _scene_json(fixtures: tuple[Fixture, ...]) -> dict:
    return {"fixtures": [{"name": f.name, "mesh": str(f.mesh), "scale": float(f.scale),
                          "pose": pose_to_json(f.T_world_fixture)} for f in fixtures]}


def _step_json(step: Step) -> dict:
    return {"name": step.name, "object_pose": pose_to_json(step.T_world_object),
            "holding": holding_to_json(step.holding),
            "q": {name: float(v) for name, v in step.q.items()}}


def plan_from_json(obj: Any, what: str = "plan") -> Plan:
    """A :class:`Plan` from its JSON object; :class:`InputError` names the first malformed field."""
    top = table(obj, what)
    if top.get("status") != "ok":
        raise InputError(f"{what}: status is {top.get('status')!r}, not 'ok'; a no_plan answer holds no plan to check")
    robot_ref = robot_from_json(top, what)
    part = table(get(top, "object", what), f"{what}: object")
    com = numbers(get(part, "com", f"{what}: object"), 3, f"{what}: object.com")
    object_ref = ObjectRef(mesh=abs_path(get(part, "mesh", f"{what}: object"), f"{what}: object.mesh"),
                           scale=positive(get(part, "scale", f"{what}: object"), f"{what}: object.scale"),
                           mass=positive(get(part, "mass", f"{what}: object"), f"{what}: object.mass"), com=com)
    fixtures = fixtures_from_json(top, what)
    steps = []
    for i, st in enumerate(array(get(top, "steps", what), f"{what}: steps")):
        where = f"{what}: steps[{i}]"
        st = table(st, where)
        holding = holding_from_json(get(st, "holding", where), where + ".holding")
        q = joint_map(get(st, "q", where), where + ".q")
        steps.append(Step(name=string(get(st, "name", where), where + ".name"),
                          T_world_object=pose_from_json(get(st, "object_pose", where), where + ".object_pose"),
                          holding=holding, q=q))
    if not steps:
        raise InputError(f"{what}: steps is empty; a plan has at least a pick and a place")
    timing = {str(k): finite(v, f"{what}: timing_s.{k}")
              for k, v in table(top.get("timing_s", {}), f"{what}: timing_s").items()}
    return Plan(strategy=string(get(top, "strategy", what), f"{what}: strategy"), robot=robot_ref,
                object=object_ref, fixtures=tuple(fixtures),
                T_world_start=pose_from_json(get(top, "start", what), f"{what}: start"),
                T_world_goal=pose_from_json(get(top, "goal", what), f"{what}: goal"),
                steps=tuple(steps), timing_s=timing, goal_index=whole(top.get("goal_index", 0), f"{what}: goal_index"),
                cost_s=None if "cost_s" not in top else finite(top["cost_s"], f"{what}: cost_s"),
                complete=flag(top.get("complete", True), f"{what}: complete"),
                lower_bound_s=None if "lower_bound_s" not in top else finite(top["lower_bound_s"],
                                                                              f"{what}: lower_bound_s"),
                motion=None if "motion" not in top else motion_from_json(top["motion"], f"{what}: motion"),
                initial_q=None if "initial_q" not in top else joint_map(top["initial_q"], f"{what}: initial_q"),
                contact=(ContactParams() if "contact_params" not in top
                         else contact_from_json(top["contact_params"], f"{what}: contact_params")),
                margins=None if "margins" not in top else margins_from_json(top["margins"], f"{what}: margins"))


def motion_answer_from_json(obj: Any, what: str = "plan-motion answer") -> MotionAnswer:
    """A :class:`MotionAnswer` from a ``plan-motion`` answer (robot, scene, motion; no object, no steps)."""
    top = table(obj, what)
    if top.get("status") != "ok":
        raise InputError(f"{what}: status is {top.get('status')!r}, not 'ok'; a no_plan answer holds no motion")
    return MotionAnswer(robot_from_json(top, what), fixtures_from_json(top, what),
                        motion_from_json(get(top, "motion", what), f"{what}: motion", needs_rest_pose=False),
                        None if "margins" not in top else margins_from_json(top["margins"], f"{what}: margins"))


def is_motion_answer(obj: Any) -> bool:
    """True for a ``plan-motion`` answer (an ``ok`` object with a motion and no steps), False for a plan."""
    return isinstance(obj, dict) and obj.get("status") == "ok" and "steps" not in obj and "motion" in obj


def robot_from_json(top: dict, what: str) -> RobotRef:
    """The ``robot`` entry of a plan (or of a ``plan-motion`` output)."""
    robot = table(get(top, "robot", what), f"{what}: robot")
    frames = table(get(robot, "tool_frames", f"{what}: robot"), f"{what}: robot.tool_frames")
    return RobotRef(
        name=string(get(robot, "name", f"{what}: robot"), f"{what}: robot.name"),
        description=abs_path(get(robot, "description", f"{what}: robot"), f"{what}: robot.description"),
        urdf=abs_path(get(robot, "urdf", f"{what}: robot"), f"{what}: robot.urdf"),
        srdf=abs_path(get(robot, "srdf", f"{what}: robot"), f"{what}: robot.srdf"),
        package_dirs=tuple(abs_path(p, f"{what}: robot.package_dirs")
                           for p in array(get(robot, "package_dirs", f"{what}: robot"), f"{what}: robot.package_dirs")),
        tool_frames={s: string(get(frames, s, f"{what}: robot.tool_frames"), f"{what}: robot.tool_frames.{s}")
                     for s in SIDES})


def fixtures_from_json(top: dict, what: str) -> tuple[Fixture, ...]:
    """The ``scene.fixtures`` of a plan (or of a ``plan-motion`` output)."""
    scene = table(get(top, "scene", what), f"{what}: scene")
    fixtures = []
    for i, fx in enumerate(array(get(scene, "fixtures", f"{what}: scene"), f"{what}: scene.fixtures")):
        where = f"{what}: scene.fixtures[{i}]"
        fx = table(fx, where)
        fixtures.append(Fixture(name=string(get(fx, "name", where), where + ".name"),
                                mesh=abs_path(get(fx, "mesh", where), where + ".mesh"),
                                scale=positive(get(fx, "scale", where), where + ".scale"),
                                T_world_fixture=pose_from_json(get(fx, "pose", where), where + ".pose"), db=None))
    return tuple(fixtures)


def read_plan_file(path: Path | str) -> Plan:
    """The plan in a JSON file (or ``-`` for stdin); :class:`InputError` if it is not a well-formed plan."""
    what = "plan" if str(path) == "-" else f"plan file {Path(path).resolve()}"
    return plan_from_json(read_json_file(path, "plan file", "give the output of `dualarm plan-pickplace`"), what)

"""The plan record of ``plan-pickplace`` and its JSON form (CONTRACT.md, "dualarm plan-pickplace").

A :class:`Plan` names everything needed to rebuild the scene without the databases:
the robot's description and URDF/SRDF, the object's mesh, the fixtures (all absolute
paths), then the key postures (:class:`Step`) in order. :meth:`Plan.to_json` writes the
contract's layout; :func:`plan_from_json` reads it back and raises :class:`InputError`
naming the malformed field. Poses are ``(4, 4)`` arrays in metres; joint values are
radians (revolute) or metres (prismatic fingers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import InputError
from ..io.jsonfile import read_json_file
from ..io.robotfile import SIDES, RobotSpec
from ..io.scene import Fixture
from ..motion.records import Motion, Segment
from ..params import ContactParams
from .goals import contact_from_json
from ..poses import pose_from_json, pose_to_json


@dataclass(frozen=True)
class Holding:
    """One arm's grasp: ``T_object_tool`` (4, 4) and the jaw ``width`` (m) between the pads."""

    T_object_tool: np.ndarray
    width: float


@dataclass(frozen=True)
class Step:
    """A key posture: the object at ``T_world_object`` (4, 4), held by the arms in ``holding``.

    ``q`` maps every non-fixed joint of the URDF to its value (a complete robot configuration).
    """

    name: str
    T_world_object: np.ndarray
    holding: Mapping[str, Holding]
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
            "contact_params": self.contact.as_json(),
        }
        if self.motion is not None:
            out["motion"] = motion_json(self.motion)
        if self.initial_q is not None:
            out["initial_q"] = {name: float(v) for name, v in self.initial_q.items()}
        out["timing_s"] = {k: round(float(v), 6) for k, v in self.timing_s.items()}
        if self.cost_s is not None:
            out["cost_s"] = round(float(self.cost_s), 6)
        return out


@dataclass(frozen=True)
class MotionAnswer:
    """The answer of ``dualarm plan-motion``: the robot, the scene's fixtures and the motion."""

    robot: RobotRef
    fixtures: tuple[Fixture, ...]
    motion: Motion

    def to_json(self) -> dict:
        return {"status": "ok", "robot": _robot_json(self.robot), "scene": _scene_json(self.fixtures),
                "motion": motion_json(self.motion)}


def _robot_json(robot: RobotRef) -> dict:
    return {"name": robot.name, "description": str(robot.description), "urdf": str(robot.urdf),
            "srdf": str(robot.srdf), "package_dirs": [str(p) for p in robot.package_dirs],
            "tool_frames": {s: robot.tool_frames[s] for s in SIDES}}


def _scene_json(fixtures: tuple[Fixture, ...]) -> dict:
    return {"fixtures": [{"name": f.name, "mesh": str(f.mesh), "scale": float(f.scale),
                          "pose": pose_to_json(f.T_world_fixture)} for f in fixtures]}


def _holding_json(holding: Mapping) -> dict:
    return {s: {"T_object_tool": pose_to_json(h.T_object_tool), "width": float(h.width)}
            for s, h in sorted(holding.items(), key=lambda item: SIDES.index(item[0]))}


def _step_json(step: Step) -> dict:
    return {"name": step.name, "object_pose": pose_to_json(step.T_world_object),
            "holding": _holding_json(step.holding),
            "q": {name: float(v) for name, v in step.q.items()}}


def motion_json(motion: Motion) -> dict:
    """CONTRACT.md's ``motion`` object: ``joint_names``, ``segments`` (plus each segment's moving ``arms``), ``duration``."""
    return {"joint_names": list(motion.joint_names), "duration": float(motion.duration),
            "segments": [_segment_json(seg) for seg in motion.segments]}


def _segment_json(seg: Segment) -> dict:
    out = {"kind": seg.kind, "arms": list(seg.arms)}
    if not seg.holding and seg.T_world_object is not None:
        out["object_pose"] = pose_to_json(seg.T_world_object)
    out["holding"] = _holding_json(seg.holding)
    out["t"] = [float(v) for v in seg.t]
    out["q"] = [[float(v) for v in row] for row in seg.q]
    return out


def plan_from_json(obj: Any, what: str = "plan") -> Plan:
    """A :class:`Plan` from its JSON object; :class:`InputError` names the first malformed field."""
    top = _table(obj, what)
    if top.get("status") != "ok":
        raise InputError(f"{what}: status is {top.get('status')!r}, not 'ok'; a no_plan answer holds no plan to check")
    robot_ref = robot_from_json(top, what)
    part = _table(_get(top, "object", what), f"{what}: object")
    com = _numbers(_get(part, "com", f"{what}: object"), 3, f"{what}: object.com")
    object_ref = ObjectRef(mesh=_abs_path(_get(part, "mesh", f"{what}: object"), f"{what}: object.mesh"),
                           scale=_positive(_get(part, "scale", f"{what}: object"), f"{what}: object.scale"),
                           mass=_positive(_get(part, "mass", f"{what}: object"), f"{what}: object.mass"), com=com)
    fixtures = fixtures_from_json(top, what)
    steps = []
    for i, st in enumerate(_list(_get(top, "steps", what), f"{what}: steps")):
        where = f"{what}: steps[{i}]"
        st = _table(st, where)
        holding = holding_from_json(_get(st, "holding", where), where + ".holding")
        q = {str(k): _finite(v, f"{where}.q.{k}") for k, v in _table(_get(st, "q", where), where + ".q").items()}
        steps.append(Step(name=_string(_get(st, "name", where), where + ".name"),
                          T_world_object=pose_from_json(_get(st, "object_pose", where), where + ".object_pose"),
                          holding=holding, q=q))
    if not steps:
        raise InputError(f"{what}: steps is empty; a plan has at least a pick and a place")
    timing = {str(k): _finite(v, f"{what}: timing_s.{k}") for k, v in _table(top.get("timing_s", {}), f"{what}: timing_s").items()}
    goal_index = top.get("goal_index", 0)
    if isinstance(goal_index, bool) or not isinstance(goal_index, int) or goal_index < 0:
        raise InputError(f"{what}: goal_index must be a whole number >= 0, got {goal_index!r}")
    return Plan(strategy=_string(_get(top, "strategy", what), f"{what}: strategy"), robot=robot_ref,
                object=object_ref, fixtures=tuple(fixtures),
                T_world_start=pose_from_json(_get(top, "start", what), f"{what}: start"),
                T_world_goal=pose_from_json(_get(top, "goal", what), f"{what}: goal"),
                steps=tuple(steps), timing_s=timing, goal_index=goal_index,
                contact=(ContactParams() if "contact_params" not in top
                         else contact_from_json(top["contact_params"], f"{what}: contact_params")))


def robot_from_json(top: dict, what: str) -> RobotRef:
    """The ``robot`` entry of a plan (or of a ``plan-motion`` output)."""
    robot = _table(_get(top, "robot", what), f"{what}: robot")
    frames = _table(_get(robot, "tool_frames", f"{what}: robot"), f"{what}: robot.tool_frames")
    return RobotRef(
        name=_string(_get(robot, "name", f"{what}: robot"), f"{what}: robot.name"),
        description=_abs_path(_get(robot, "description", f"{what}: robot"), f"{what}: robot.description"),
        urdf=_abs_path(_get(robot, "urdf", f"{what}: robot"), f"{what}: robot.urdf"),
        srdf=_abs_path(_get(robot, "srdf", f"{what}: robot"), f"{what}: robot.srdf"),
        package_dirs=tuple(_abs_path(p, f"{what}: robot.package_dirs")
                           for p in _list(_get(robot, "package_dirs", f"{what}: robot"), f"{what}: robot.package_dirs")),
        tool_frames={s: _string(_get(frames, s, f"{what}: robot.tool_frames"), f"{what}: robot.tool_frames.{s}")
                     for s in SIDES})


def fixtures_from_json(top: dict, what: str) -> tuple[Fixture, ...]:
    """The ``scene.fixtures`` of a plan (or of a ``plan-motion`` output)."""
    scene = _table(_get(top, "scene", what), f"{what}: scene")
    fixtures = []
    for i, fx in enumerate(_list(_get(scene, "fixtures", f"{what}: scene"), f"{what}: scene.fixtures")):
        where = f"{what}: scene.fixtures[{i}]"
        fx = _table(fx, where)
        fixtures.append(Fixture(name=_string(_get(fx, "name", where), where + ".name"),
                                mesh=_abs_path(_get(fx, "mesh", where), where + ".mesh"),
                                scale=_positive(_get(fx, "scale", where), where + ".scale"),
                                T_world_fixture=pose_from_json(_get(fx, "pose", where), where + ".pose"), db=None))
    return tuple(fixtures)


def holding_from_json(value: Any, where: str) -> dict[str, Holding]:
    """A ``holding`` table (arm -> ``T_object_tool`` and ``width``) of a step or a motion segment."""
    holding = {}
    for side, h in _table(value, where).items():
        if side not in SIDES:
            raise InputError(f"{where}: unknown arm {side!r}; the arms are {', '.join(SIDES)}")
        h = _table(h, f"{where}.{side}")
        holding[side] = Holding(pose_from_json(_get(h, "T_object_tool", f"{where}.{side}"), f"{where}.{side}.T_object_tool"),
                                _finite(_get(h, "width", f"{where}.{side}"), f"{where}.{side}.width"))
    return holding


def read_plan_file(path: Path | str) -> Plan:
    """The plan in a JSON file (or ``-`` for stdin); :class:`InputError` if it is not a well-formed plan."""
    what = "plan" if str(path) == "-" else f"plan file {Path(path).resolve()}"
    return plan_from_json(read_json_file(path, "plan file", "give the output of `dualarm plan-pickplace`"), what)


def _get(table: dict, key: str, where: str) -> Any:
    if key not in table:
        raise InputError(f"{where}: lacks {key!r}; see CONTRACT.md for the plan's fields")
    return table[key]


def _table(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise InputError(f"{where}: expected a JSON object, got {type(value).__name__}")
    return value


def _list(value: Any, where: str) -> list:
    if not isinstance(value, list):
        raise InputError(f"{where}: expected a JSON array, got {type(value).__name__}")
    return value


def _string(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise InputError(f"{where}: expected a non-empty string, got {value!r}")
    return value


def _abs_path(value: Any, where: str) -> Path:
    path = Path(_string(value, where))
    if not path.is_absolute():
        raise InputError(f"{where}: {value!r} is not an absolute path; a plan names its files by absolute paths")
    return path


def _finite(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _positive(value: Any, where: str) -> float:
    value = _finite(value, where)
    if value <= 0:
        raise InputError(f"{where}: must be positive, got {value}")
    return value


def _numbers(value: Any, n: int, where: str) -> np.ndarray:
    items = _list(value, where)
    if len(items) != n:
        raise InputError(f"{where}: expected {n} numbers, got {items!r}")
    return np.array([_finite(v, where) for v in items])

"""The validator's own reader of the documents it judges: a plan, or a ``plan-motion`` answer.

It reads the JSON of docs/contract.md into small records, independently of the planner's plan
record. Structural faults (a missing field, a string for a number, NaN, a relative path)
raise :class:`InputError` (exit 2) naming the field; whether the values make a valid plan is
for the claims to judge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..poses import pose_from_json

DEFAULT_CONTACT = {"friction": 0.5, "sink_allowance": 0.002, "band": 0.0002}
MAX_MOTION_ROWS = 100_000   # the planner writes a row every --control-period (0.01 s default): 16 min of motion


@dataclass(frozen=True)
class Grasp:
    T_object_tool: np.ndarray
    width: float


@dataclass(frozen=True)
class StepDoc:
    name: str
    T_world_object: np.ndarray
    holding: dict[str, Grasp]
    q: dict[str, float]


@dataclass(frozen=True)
class SegmentDoc:
    kind: str
    holding: dict[str, Grasp]
    T_world_object: np.ndarray | None
    t: np.ndarray
    q: list            # rows as given (lists of numbers), so that a row of the wrong length is a claim, not a crash
    margins: dict[str, float] = field(default_factory=dict)   # the segment's own tighter margins (m), by class
    margins_why: str | None = None
    qd: np.ndarray | None = None     # (K, nq) rad/s by joint_names, when the plan records velocities with its rows
    qdd: np.ndarray | None = None    # (K, nq) rad/s^2, when it records accelerations
    tasks: dict[str, str] = field(default_factory=dict)   # side -> its own task, where both arms move (else: kind)

    def task(self, side: str) -> str:
        """What arm ``side`` does in the segment: its entry in ``tasks``, else the segment's ``kind``."""
        return self.tasks.get(side, self.kind)


@dataclass(frozen=True)
class MotionDoc:
    joint_names: list[str]
    segments: list[SegmentDoc]


@dataclass(frozen=True)
class FixtureDoc:
    name: str
    mesh: Path
    scale: float
    T_world_fixture: np.ndarray


@dataclass(frozen=True)
class Document:
    """A plan (``steps`` non-empty, ``object`` given) or a motion alone (``steps`` empty, ``object`` None)."""

    robot: dict
    fixtures: list[FixtureDoc]
    object_mesh: Path | None = None
    object_scale: float = 1.0
    object_mass: float = 0.0
    object_com: np.ndarray | None = None
    T_world_start: np.ndarray | None = None
    T_world_goal: np.ndarray | None = None
    steps: list[StepDoc] = field(default_factory=list)
    motion: MotionDoc | None = None
    contact: dict = field(default_factory=dict)
    contact_given: bool = False
    initial_q: dict[str, float] | None = None
    margins: dict[str, float] | None = None      # the plan's clearance margins (m) by class; None: an older plan

    @property
    def is_plan(self) -> bool:
        return self.object_mesh is not None


def _need(table: Any, key: str, where: str) -> Any:
    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a JSON object, got {type(table).__name__}")
    if key not in table:
        raise InputError(f"{where}: lacks {key!r}; see docs/contract.md for the fields")
    return table[key]


def _kind(value: Any, kind: type, where: str) -> Any:
    if not isinstance(value, kind):
        raise InputError(f"{where}: expected a JSON {'object' if kind is dict else 'array'}, got {type(value).__name__}")
    return value


def _number(value: Any, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or (positive and value <= 0):
        raise InputError(f"{where}: expected a finite{' positive' if positive else ''} number, got {value!r}")
    return float(value)


def _path(value: Any, where: str) -> Path:
    if not isinstance(value, str) or not Path(value).is_absolute():
        raise InputError(f"{where}: expected an absolute path (a plan names its files absolutely), got {value!r}")
    return Path(value)


def _joint_values(table: Any, where: str) -> dict[str, float]:
    return {str(k): _number(v, f"{where}.{k}") for k, v in _kind(table, dict, where).items()}


def _holding(table: Any, where: str) -> dict[str, Grasp]:
    out = {}
    for side, g in _kind(table, dict, where).items():
        if side not in ("right", "left"):
            raise InputError(f"{where}: unknown arm {side!r}; the arms are right and left")
        at = f"{where}.{side}"
        out[side] = Grasp(pose_from_json(_need(g, "T_object_tool", at), at + ".T_object_tool"),
                          _number(_need(g, "width", at), at + ".width"))
    return out


def _tasks(table: Any, where: str) -> dict[str, str]:
    """What each arm does (side -> a kind); which kinds are known is for ``motion.form`` to say."""
    out = {}
    for side, task in _kind(table, dict, where).items():
        if side not in ("right", "left"):
            raise InputError(f"{where}: unknown arm {side!r}; the arms are right and left")
        if not isinstance(task, str):
            raise InputError(f"{where}.{side}: expected a string (a kind such as 'transit'), got {task!r}")
        out[side] = task
    return out


def _margins(table: Any, where: str) -> dict[str, float]:
    """Clearance margins by class name (m, finite, >= 0); which names are known is for the claims to say."""
    out = {str(k): _number(v, f"{where}.{k}") for k, v in _kind(table, dict, where).items()}
    bad = [k for k, v in out.items() if v < 0]
    if bad:
        raise InputError(f"{where}.{bad[0]}: a margin is a distance, >= 0 m; got {out[bad[0]]!r}")
    return out


def _rates(value: Any, k: int, n: int, where: str) -> np.ndarray | None:
    """A segment's ``qd`` or ``qdd``: ``k`` rows of ``n`` finite numbers (the shape of its ``q``), or None."""
    if value is None:
        return None
    rows = [[_number(v, f"{where}[{i}]") for v in _kind(row, list, f"{where}[{i}]")]
            for i, row in enumerate(_kind(value, list, where))]
    if len(rows) != k or any(len(row) != n for row in rows):
        raise InputError(f"{where}: expected {k} rows of {n} numbers, one per row of q and joint name")
    return np.array(rows, dtype=float).reshape(k, n)


def _motion(table: Any, where: str) -> MotionDoc:
    names = _kind(_need(table, "joint_names", where), list, where + ".joint_names")
    items = _kind(_need(table, "segments", where), list, where + ".segments")
    rows = sum(len(s["q"]) for s in items if isinstance(s, dict) and isinstance(s.get("q"), list))
    if rows > MAX_MOTION_ROWS:
        raise InputError(f"{where}: {rows} rows of q, more than the {MAX_MOTION_ROWS} (16 min at 0.01 s a row) a plan of "
                         "dualarm's can have; give the planner's output")
    segments = []
    for i, s in enumerate(items):
        at = f"{where}.segments[{i}]"
        kind = _need(s, "kind", at)
        if not isinstance(kind, str):
            raise InputError(f"{at}.kind: expected a string, got {kind!r}")
        t = np.array([_number(v, f"{at}.t") for v in _kind(_need(s, "t", at), list, at + ".t")])
        rows = [[_number(v, f"{at}.q[{k}]") for v in _kind(row, list, f"{at}.q[{k}]")]
                for k, row in enumerate(_kind(_need(s, "q", at), list, at + ".q"))]
        pose = pose_from_json(s["object_pose"], at + ".object_pose") if s.get("object_pose") is not None else None
        why = s.get("margins_why")
        if why is not None and not isinstance(why, str):
            raise InputError(f"{at}.margins_why: expected a string, got {why!r}")
        rates = [_rates(s.get(key), len(rows), len(names), f"{at}.{key}") for key in ("qd", "qdd")]
        segments.append(SegmentDoc(kind, _holding(s.get("holding", {}), at + ".holding"), pose, t, rows,
                                   _margins(s.get("margins") or {}, at + ".margins"), why, *rates,
                                   _tasks(s.get("tasks") or {}, at + ".tasks")))
    return MotionDoc([str(n) for n in names], segments)


def read_document(obj: Any, what: str = "plan") -> Document:
    """The :class:`Document` in a decoded JSON value; :class:`InputError` names the first malformed field."""
    _kind(obj, dict, what)
    if obj.get("status") != "ok":
        raise InputError(f"{what}: status is {obj.get('status')!r}, not 'ok'; a no_plan answer holds nothing to check")
    robot = _kind(_need(obj, "robot", what), dict, f"{what}: robot")
    for key in ("urdf", "srdf"):
        _path(_need(robot, key, f"{what}: robot"), f"{what}: robot.{key}")
    _path(_need(robot, "description", f"{what}: robot"), f"{what}: robot.description")
    fixtures = []
    for i, fx in enumerate(_kind(_need(_need(obj, "scene", what), "fixtures", f"{what}: scene"), list,
                                 f"{what}: scene.fixtures")):
        at = f"{what}: scene.fixtures[{i}]"
        name = _need(fx, "name", at)
        if not isinstance(name, str) or not name:
            raise InputError(f"{at}.name: expected a non-empty string, got {name!r}")
        fixtures.append(FixtureDoc(name, _path(_need(fx, "mesh", at), at + ".mesh"),
                                   _number(fx.get("scale", 1.0), at + ".scale", positive=True),
                                   pose_from_json(_need(fx, "pose", at), at + ".pose")))
    motion = _motion(obj["motion"], f"{what}: motion") if obj.get("motion") is not None else None
    contact = dict(DEFAULT_CONTACT)
    given = obj.get("contact_params")
    if given is not None:
        for key in DEFAULT_CONTACT:
            if key in _kind(given, dict, f"{what}: contact_params"):
                contact[key] = _number(given[key], f"{what}: contact_params.{key}")
        if not (contact["friction"] >= 0 and 0 <= contact["sink_allowance"] <= 0.05
                and 1e-9 <= contact["band"] <= 0.01):
            raise InputError(f"{what}: contact_params {contact}: friction must not be negative, sink_allowance must be "
                             "from 0 to 0.05 m and band from 1e-09 to 0.01 m (the contract's limits)")
    initial = obj.get("initial_q", (obj.get("motion") or {}).get("initial_q"))
    initial = _joint_values(initial, f"{what}: initial_q") if initial is not None else None
    margins = _margins(obj["margins"], f"{what}: margins") if obj.get("margins") is not None else None
    if "steps" not in obj:
        if motion is None:
            raise InputError(f"{what}: has neither steps (a plan) nor a motion (plan-motion); nothing to check")
        return Document(robot=robot, fixtures=fixtures, motion=motion, contact=contact,
                        contact_given=given is not None, initial_q=initial, margins=margins)
    part = _need(obj, "object", what)
    com = _kind(_need(part, "com", f"{what}: object"), list, f"{what}: object.com")
    if len(com) != 3:
        raise InputError(f"{what}: object.com: expected 3 numbers, got {com!r}")
    steps = []
    for i, st in enumerate(_kind(obj["steps"], list, f"{what}: steps")):
        at = f"{what}: steps[{i}]"
        name = _need(st, "name", at)
        steps.append(StepDoc(str(name), pose_from_json(_need(st, "object_pose", at), at + ".object_pose"),
                             _holding(_need(st, "holding", at), at + ".holding"), _joint_values(_need(st, "q", at), at + ".q")))
    if not steps:
        raise InputError(f"{what}: steps is empty; a plan has at least a pick and a place")
    return Document(robot=robot, fixtures=fixtures,
                    object_mesh=_path(_need(part, "mesh", f"{what}: object"), f"{what}: object.mesh"),
                    object_scale=_number(part.get("scale", 1.0), f"{what}: object.scale", positive=True),
                    object_mass=_number(_need(part, "mass", f"{what}: object"), f"{what}: object.mass", positive=True),
                    object_com=np.array([_number(v, f"{what}: object.com") for v in com]),
                    T_world_start=pose_from_json(_need(obj, "start", what), f"{what}: start"),
                    T_world_goal=pose_from_json(_need(obj, "goal", what), f"{what}: goal"),
                    steps=steps, motion=motion, contact=contact, contact_given=given is not None, initial_q=initial,
                    margins=margins)

"""A motion's JSON form (docs/contract.md, "The plan's motion"): the writer and the reader of the one motion
record (:class:`~dualarm_cli.motion.records.Motion`), and of the ``holding`` table of steps and segments.

:func:`motion_from_json` checks the layout (names, row lengths, rising times, a rest pose
where nothing holds the object) and raises :class:`InputError` naming the malformed field;
it does not check the physics (that is ``dualarm check``'s work).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..errors import InputError
from ..io.robotfile import SIDES
from ..motion.records import Grip, Motion, Segment
from ..params import CLEARANCE_CLASSES
from ..poses import pose_from_json, pose_to_json
from .fields import array, finite, get, string, table


def holding_to_json(holding: Mapping[str, Grip]) -> dict:
    """``{side: {"T_object_tool": POSE, "width": m}}``, right before left."""
    return {s: {"T_object_tool": pose_to_json(h.T_object_tool), "width": float(h.width)}
            for s, h in sorted(holding.items(), key=lambda item: SIDES.index(item[0]))}


def holding_from_json(value: Any, where: str) -> dict[str, Grip]:
    """A ``holding`` table (arm -> ``T_object_tool`` and ``width``) of a step or a motion segment."""
    holding = {}
    for side, h in table(value, where).items():
        if side not in SIDES:
            raise InputError(f"{where}: unknown arm {side!r}; the arms are {', '.join(SIDES)}")
        h = table(h, f"{where}.{side}")
        holding[side] = Grip(pose_from_json(get(h, "T_object_tool", f"{where}.{side}"), f"{where}.{side}.T_object_tool"),
                             finite(get(h, "width", f"{where}.{side}"), f"{where}.{side}.width"))
    return holding


def margins_to_json(margins: Mapping[str, float]) -> dict:
    """``{class: metres}`` in the order of :data:`~dualarm_cli.params.CLEARANCE_CLASSES` (docs/clearance.md)."""
    return {c: float(margins[c]) for c in CLEARANCE_CLASSES if c in margins}


def margins_from_json(value: Any, where: str) -> dict[str, float]:
    """A ``margins`` table (clearance class -> metres, >= 0) of a plan or a segment."""
    out = {}
    for name, v in table(value, where).items():
        if name not in CLEARANCE_CLASSES:
            raise InputError(f"{where}: unknown clearance class {name!r}; the classes are {', '.join(CLEARANCE_CLASSES)}")
        out[name] = finite(v, f"{where}.{name}")
        if out[name] < 0:
            raise InputError(f"{where}.{name} = {out[name]!r}: a margin is a distance >= 0 (m)")
    return out


def motion_to_json(motion: Motion) -> dict:
    """The ``motion`` object: ``joint_names``, ``duration`` (s), ``segments`` (each with its moving ``arms``)."""
    out = {"joint_names": list(motion.joint_names), "duration": float(motion.duration)}
    if motion.control_period is not None:
        out["control_period"] = float(motion.control_period)
    out["segments"] = [_segment_json(seg) for seg in motion.segments]
    return out


def _segment_json(seg: Segment) -> dict:
    out = {"kind": seg.kind, "arms": list(seg.arms)}
    if seg.tasks:
        out["tasks"] = {s: seg.tasks[s] for s in SIDES if s in seg.tasks}
    if not seg.holding and seg.T_world_object is not None:
        out["object_pose"] = pose_to_json(seg.T_world_object)
    out["holding"] = holding_to_json(seg.holding)
    if seg.margins:
        out["margins"] = margins_to_json(seg.margins)
        out["margins_why"] = seg.margins_why
    out["t"] = [float(v) for v in seg.t]
    out["q"] = [[float(v) for v in row] for row in seg.q]
    for name, rows in (("qd", seg.qd), ("qdd", seg.qdd)):
        if rows is not None:
            out[name] = [[float(v) for v in row] for row in rows]
    return out


def motion_from_json(value: Any, what: str, needs_rest_pose: bool = True) -> Motion:
    """A :class:`Motion` from the JSON ``motion`` object; ``needs_rest_pose``: a segment
    holding nothing must give ``object_pose`` (False for a ``plan-motion`` answer, which has no object)."""
    top = table(value, what)
    names = tuple(string(n, f"{what}.joint_names[{i}]")
                  for i, n in enumerate(array(get(top, "joint_names", what), f"{what}.joint_names")))
    if not names or len(set(names)) != len(names):
        raise InputError(f"{what}.joint_names: expected distinct joint names, got {list(names)!r}")
    items = array(get(top, "segments", what), f"{what}.segments")
    if not items:
        raise InputError(f"{what}.segments: empty; a motion has at least one segment")
    period = None
    if "control_period" in top:
        period = finite(top["control_period"], f"{what}.control_period")
        if period <= 0:
            raise InputError(f"{what}.control_period = {period!r}: the rows' spacing is a positive number of seconds")
    segments, previous_end = [], -np.inf
    for i, item in enumerate(items):
        segment = _segment_from_json(item, names, f"{what}.segments[{i}]", needs_rest_pose)
        if segment.t[0] < previous_end:
            raise InputError(f"{what}.segments[{i}].t: starts at {segment.t[0]} s, before the previous segment ends "
                             f"({previous_end} s)")
        segments.append(segment)
        previous_end = segment.t[-1]
    return Motion(names, tuple(segments), period)


def _segment_from_json(item: Any, names: tuple[str, ...], where: str, needs_rest_pose: bool) -> Segment:
    item = table(item, where)
    holding = holding_from_json(get(item, "holding", where), where + ".holding")
    if "object_pose" in item:
        T_world_object = pose_from_json(item["object_pose"], where + ".object_pose")
    elif not holding and needs_rest_pose:
        raise InputError(f"{where}: lacks 'object_pose'; a segment where no arm holds the object says where it rests")
    else:
        T_world_object = None
    t = np.array([finite(v, f"{where}.t[{k}]") for k, v in enumerate(array(get(item, "t", where), where + ".t"))])
    rows = array(get(item, "q", where), where + ".q")
    if len(t) < 1 or len(rows) != len(t):
        raise InputError(f"{where}: t has {len(t)} times and q {len(rows)} rows; they must be as many, at least one")
    if np.any(np.diff(t) <= 0):
        raise InputError(f"{where}.t: times must rise strictly within a segment")
    q = _table(rows, len(names), f"{where}.q")
    qd, qdd = (_table(array(item[name], f"{where}.{name}"), len(names), f"{where}.{name}", len(t))
               if name in item else None for name in ("qd", "qdd"))
    tasks = {}
    for side, task in table(item.get("tasks", {}), where + ".tasks").items():
        if side not in SIDES:
            raise InputError(f"{where}.tasks: unknown arm {side!r}; the arms are {', '.join(SIDES)}")
        tasks[side] = string(task, f"{where}.tasks.{side}")
    arms = tuple(string(a, f"{where}.arms[{k}]") for k, a in enumerate(array(item.get("arms", []), where + ".arms")))
    if set(arms) - set(SIDES):
        raise InputError(f"{where}.arms: {list(arms)!r}; the arms are {', '.join(SIDES)}")
    margins = margins_from_json(item["margins"], where + ".margins") if "margins" in item else {}
    why = string(item.get("margins_why", ""), where + ".margins_why") if margins else ""
    return Segment(string(get(item, "kind", where), where + ".kind"), arms, holding,
                   None if holding else T_world_object, t, q, margins, why, qd, qdd, tasks)


def _table(rows: list, width: int, where: str, count: int | None = None) -> np.ndarray:
    """Rows (K, ``width``) of finite numbers (``count`` of them when given, the segment's times)."""
    if count is not None and len(rows) != count:
        raise InputError(f"{where}: {len(rows)} rows for {count} times; give one row a time")
    out = np.empty((len(rows), width))
    for k, row in enumerate(rows):
        row = array(row, f"{where}[{k}]")
        if len(row) != width:
            raise InputError(f"{where}[{k}]: {len(row)} values for {width} joint_names")
        out[k] = [finite(v, f"{where}[{k}]") for v in row]
    return out

"""A plan's ``motion`` read from its JSON form (CONTRACT.md, "The plan's motion").

:func:`motion_from_json` checks the layout (names, row lengths, rising times, a rest pose
where nothing holds the object) and raises :class:`InputError` naming the malformed field;
it does not check the physics (that is ``dualarm check``'s work). :meth:`Motion.at` gives
the configuration at any time: between rows the robot moves on the straight line in joint
space, as the contract says.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..errors import InputError
from ..poses import pose_from_json
from .plan import Holding, _finite, _get, _list, _string, _table, holding_from_json


@dataclass(frozen=True)
class MotionSegment:
    """One segment: its ``kind``, the arms ``holding`` the object, the object's rest pose
    ``T_world_object`` (4, 4) where nothing holds it (None when held, or when there is no
    object), times ``t`` (K,) s rising strictly and rows ``q`` (K, J) in the motion's joint order."""

    kind: str
    holding: Mapping[str, Holding]
    T_world_object: np.ndarray | None
    t: np.ndarray
    q: np.ndarray


@dataclass(frozen=True)
class Motion:
    """``joint_names`` (J,) and the ``segments`` in order of execution."""

    joint_names: tuple[str, ...]
    segments: tuple[MotionSegment, ...]

    @property
    def start(self) -> float:
        return float(self.segments[0].t[0])

    @property
    def end(self) -> float:
        return float(self.segments[-1].t[-1])

    def segment_at(self, time: float) -> int:
        """The index of the segment running at ``time`` (at a boundary: the one that begins there)."""
        starts = np.array([s.t[0] for s in self.segments])
        return int(np.clip(np.searchsorted(starts, time, side="right") - 1, 0, len(self.segments) - 1))

    def at(self, time: float) -> tuple[int, np.ndarray]:
        """The segment index and the configuration (J,) at ``time`` (clamped to the motion's span)."""
        index = self.segment_at(time)
        t, q = self.segments[index].t, self.segments[index].q
        k = int(np.clip(np.searchsorted(t, time, side="right") - 1, 0, len(t) - 1))
        if k == len(t) - 1:
            return index, q[k].copy()
        s = float(np.clip((time - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0))
        return index, (1.0 - s) * q[k] + s * q[k + 1]

    def q_by_name(self, q: np.ndarray) -> dict[str, float]:
        return dict(zip(self.joint_names, map(float, q)))


def motion_from_json(value: Any, what: str, needs_rest_pose: bool = True) -> Motion:
    """A :class:`Motion` from the JSON ``motion`` object; ``needs_rest_pose``: a segment
    holding nothing must give ``object_pose`` (False for a ``plan-motion`` output, which has no object)."""
    top = _table(value, what)
    names = tuple(_string(n, f"{what}.joint_names[{i}]")
                  for i, n in enumerate(_list(_get(top, "joint_names", what), f"{what}.joint_names")))
    if not names or len(set(names)) != len(names):
        raise InputError(f"{what}.joint_names: expected distinct joint names, got {list(names)!r}")
    segments, previous_end = [], -np.inf
    items = _list(_get(top, "segments", what), f"{what}.segments")
    if not items:
        raise InputError(f"{what}.segments: empty; a motion has at least one segment")
    for i, item in enumerate(items):
        where = f"{what}.segments[{i}]"
        item = _table(item, where)
        holding = holding_from_json(_get(item, "holding", where), where + ".holding")
        if "object_pose" in item:
            T_world_object = pose_from_json(item["object_pose"], where + ".object_pose")
        elif not holding and needs_rest_pose:
            raise InputError(f"{where}: lacks 'object_pose'; a segment where no arm holds the object says where it rests")
        else:
            T_world_object = None
        t = np.array([_finite(v, f"{where}.t[{k}]") for k, v in enumerate(_list(_get(item, "t", where), where + ".t"))])
        rows = _list(_get(item, "q", where), where + ".q")
        if len(t) < 1 or len(rows) != len(t):
            raise InputError(f"{where}: t has {len(t)} times and q {len(rows)} rows; they must be as many, at least one")
        if np.any(np.diff(t) <= 0):
            raise InputError(f"{where}.t: times must rise strictly within a segment")
        if t[0] < previous_end:
            raise InputError(f"{where}.t: starts at {t[0]} s, before the previous segment ends ({previous_end} s)")
        q = np.empty((len(rows), len(names)))
        for k, row in enumerate(rows):
            row = _list(row, f"{where}.q[{k}]")
            if len(row) != len(names):
                raise InputError(f"{where}.q[{k}]: {len(row)} values for {len(names)} joint_names")
            q[k] = [_finite(v, f"{where}.q[{k}]") for v in row]
        segments.append(MotionSegment(_string(_get(item, "kind", where), where + ".kind"), holding,
                                      None if holding else T_world_object, t, q))
        previous_end = t[-1]
    return Motion(names, tuple(segments))

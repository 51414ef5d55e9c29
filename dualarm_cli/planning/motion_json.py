"""A plan's ``motion`` read from its JSON form (CONTRACT.md, "The plan's motion"): the reader of the one motion
record (:class:`~dualarm_cli.motion.records.Motion`; ``planning.plan.motion_json`` is its writer).

:func:`motion_from_json` checks the layout (names, row lengths, rising times, a rest pose
where nothing holds the object) and raises :class:`InputError` naming the malformed field;
it does not check the physics (that is ``dualarm check``'s work). :meth:`Motion.at` gives
the configuration at any time: between rows the robot moves on the straight line in joint
space, as the contract says.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError
from ..io.robotfile import SIDES
from ..motion.records import Motion, Segment
from ..poses import pose_from_json
from .plan import _finite, _get, _list, _string, _table, holding_from_json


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
        arms = tuple(_string(a, f"{where}.arms[{k}]") for k, a in enumerate(_list(item.get("arms", []), where + ".arms")))
        if set(arms) - set(SIDES):
            raise InputError(f"{where}.arms: {list(arms)!r}; the arms are {', '.join(SIDES)}")
        segments.append(Segment(_string(_get(item, "kind", where), where + ".kind"), arms, holding,
                                None if holding else T_world_object, t, q))
        previous_end = t[-1]
    return Motion(names, tuple(segments))

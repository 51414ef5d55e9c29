"""Goal sets of ``plan-pickplace`` (CONTRACT.md, "Goal sets").

A goal candidate is an object pose ``T_world_object`` (4, 4), m, plus the contact parameters
``plan-place`` judged it with (its line's ``"contact_params"``, when the line carries them),
so that the planner judges the goal with the same friction, sink allowance and band.
Candidates are tried in order; the first feasible one is planned to.

:func:`goals_from_lines` reads ``plan-place``'s JSON Lines (``--goal -``) and raises
:class:`InputError` naming the line and the field.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from ..errors import InputError, NoSolution
from ..params import ContactParams
from ..poses import parse_pose, pose_from_json

CONTACT_KEYS = ("friction", "sink_allowance", "band")


@dataclass(frozen=True)
class Goal:
    """One goal candidate: the object at ``T_world_object`` (4, 4); ``contact`` as judged by plan-place, or None."""

    T_world_object: np.ndarray
    contact: ContactParams | None = None


def contact_from_json(obj: Any, where: str) -> ContactParams:
    """The :class:`~dualarm_cli.params.ContactParams` of a ``"contact_params"`` object (three non-negative numbers)."""
    if not isinstance(obj, dict):
        raise InputError(f"{where}: contact_params must be a JSON object with {', '.join(CONTACT_KEYS)}")
    unknown = sorted(set(obj) - set(CONTACT_KEYS))
    missing = [k for k in CONTACT_KEYS if k not in obj]
    if unknown or missing:
        raise InputError(f"{where}: contact_params needs exactly {', '.join(CONTACT_KEYS)}"
                         + (f"; unknown {', '.join(unknown)}" if unknown else "")
                         + (f"; missing {', '.join(missing)}" if missing else ""))
    values = {}
    for key in CONTACT_KEYS:
        v = obj[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise InputError(f"{where}: contact_params.{key} must be a finite number >= 0, got {v!r}")
        values[key] = float(v)
    return ContactParams(**values)


def goal_from_json(obj: Any, where: str) -> Goal:
    """A goal from a pose (JSON object or command-line text) or a plan-place line (``{"pose": ..., ...}``)."""
    if isinstance(obj, str):
        return Goal(parse_pose(obj, where))
    if isinstance(obj, dict) and "pose" in obj:
        contact = obj.get("contact_params")
        return Goal(pose_from_json(obj["pose"], f"{where} pose"),
                    None if contact is None else contact_from_json(contact, where))
    return Goal(pose_from_json(obj, where))


def goals_from_lines(lines: Iterable[str], what: str = "--goal -") -> list[Goal]:
    """Every placement of ``plan-place``'s JSON Lines output, in order (blank lines skipped).

    :class:`NoSolution` when the input is plan-place's ``no_plan`` answer; :class:`InputError`
    for a line that is not JSON or has no ``"pose"``, or for no line at all.
    """
    goals = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        where = f"{what}: line {number}"
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            raise InputError(f"{where} is not JSON ({line.strip()[:60]!r}); pipe in the output of "
                             "`dualarm plan-place`") from None
        if isinstance(obj, dict) and obj.get("status") == "no_plan":
            raise NoSolution(f"no goal: plan-place found no placement ({obj.get('reason', 'no reason given')})")
        if not isinstance(obj, dict) or "pose" not in obj:
            raise InputError(f'{where} has no "pose"; pipe in the output of `dualarm plan-place`')
        goals.append(goal_from_json(obj, where))
    if not goals:
        raise InputError(f"{what}: no placement on stdin; pipe in the output of `dualarm plan-place`")
    return goals

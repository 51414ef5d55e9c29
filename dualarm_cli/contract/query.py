"""A line of ``plan-pickplace --queries`` (docs/contract.md, "Batch queries").

``{"id", "start", "goal" (a pose or a list of goal candidates), "strategy", "mass", "time_limit"}``, only
``start`` and ``goal`` required; poses as JSON or command-line text, goals also as
``plan-place`` lines.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..io.jsonfile import loads_json
from ..poses import parse_pose, pose_from_json
from .fields import is_finite_number
from .placement import GoalCandidate, goal_from_json

QUERY_KEYS = ("id", "start", "goal", "strategy", "mass", "time_limit")


@dataclass(frozen=True)
class QueryLine:
    """One line of a batch: its ``id`` (any JSON value), start pose (4, 4), goal candidates, and the
    ``strategy``, ``mass`` (kg) and ``time_limit`` (s) when the line gives them (None: the command's flags)."""

    id: Any
    T_world_start: np.ndarray
    goals: tuple[GoalCandidate, ...]
    strategy: str | None
    mass: float | None
    time_limit: float | None = None


def check_time_limit(time_limit: Any, what: str = "--time-limit") -> None:
    """:class:`InputError` naming ``what`` unless ``time_limit`` is None or a positive, finite number of seconds."""
    if time_limit is not None and not (is_finite_number(time_limit) and time_limit > 0):
        raise InputError(f"{what} {time_limit!r}: must be a positive number of seconds")


def query_id(line: str) -> Any:
    """The ``id`` of a line if it is a JSON object with one (to label an error), else None."""
    try:
        obj = loads_json(line, "", "")
    except InputError:
        return None
    return obj.get("id") if isinstance(obj, dict) else None


def parse_query(line: str, where: str) -> QueryLine:
    """A :class:`QueryLine` of one JSON line (only ``start`` and ``goal`` required); :class:`InputError` if malformed."""
    obj = loads_json(line, where, "each line is one query object")
    if not isinstance(obj, dict):
        raise InputError(f"{where}: expected a JSON object with start and goal, got {type(obj).__name__}")
    unknown = sorted(set(obj) - set(QUERY_KEYS))
    if unknown:
        raise InputError(f"{where}: unknown field {', '.join(unknown)}; a query has {', '.join(QUERY_KEYS)}")
    for key in ("start", "goal"):
        if key not in obj:
            raise InputError(f"{where}: lacks {key!r}; a query needs start and goal poses")
    raw_goals = obj["goal"] if isinstance(obj["goal"], list) else [obj["goal"]]
    if not raw_goals:
        raise InputError(f"{where}: goal is an empty list; give a pose or a list of poses")
    goals = tuple(goal_from_json(g, f"{where}: goal[{k}]" if isinstance(obj["goal"], list) else f"{where}: goal")
                  for k, g in enumerate(raw_goals))
    strategy, mass = obj.get("strategy"), obj.get("mass")
    if strategy is not None and not isinstance(strategy, str):
        raise InputError(f"{where}: strategy must be a string such as \"auto\" or \"handover\", got {strategy!r}")
    if mass is not None and not is_finite_number(mass):
        raise InputError(f"{where}: mass must be a number of kilograms, got {mass!r}")
    limit = obj.get("time_limit")
    check_time_limit(limit, f"{where}: time_limit")
    start = obj["start"]
    T_start = parse_pose(start, f"{where}: start") if isinstance(start, str) else pose_from_json(start, f"{where}: start")
    return QueryLine(id=obj.get("id"), T_world_start=T_start, goals=goals, strategy=strategy,
                     mass=None if mass is None else float(mass), time_limit=None if limit is None else float(limit))

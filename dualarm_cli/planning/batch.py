"""Batch queries of ``plan-pickplace`` (CONTRACT.md, "Batch queries"): JSON Lines in, one answer a line out.

Each line is ``{"id", "start", "goal" (a pose or a list of goal candidates), "strategy",
"mass"}``, only ``start`` and ``goal`` required. :func:`answer_queries` answers them in input
order on one :class:`~dualarm_cli.planning.pickplace.PickPlaceSession` (databases, scene,
robot and IK pool loaded once): the plan, the ``no_plan`` object, or ``{"status": "error"}``
for a bad line, each with the line's ``id``. A bad line never stops the batch.
"""

from __future__ import annotations

import json
import multiprocessing
from dataclasses import dataclass
from typing import Any, Iterable, Iterator

import numpy as np

from ..errors import InputError, NoSolution
from ..poses import parse_pose, pose_from_json
from .goals import Goal, goal_from_json

QUERY_KEYS = ("id", "start", "goal", "strategy", "mass")


@dataclass(frozen=True)
class Query:
    """One line of a batch: its ``id`` (any JSON value), start pose (4, 4), goal candidates, and the
    ``strategy`` and ``mass`` (kg) when the line gives them (None: the command's flags)."""

    id: Any
    T_world_start: np.ndarray
    goals: tuple[Goal, ...]
    strategy: str | None
    mass: float | None


def query_id(line: str) -> Any:
    """The ``id`` of a line if it is a JSON object with one (to label an error), else None."""
    try:
        obj = json.loads(line)
    except json.JSONDecodeError:
        return None
    return obj.get("id") if isinstance(obj, dict) else None


def parse_query(line: str, where: str) -> Query:
    """A :class:`Query` of one JSON line (only ``start`` and ``goal`` required); :class:`InputError` if malformed."""
    try:
        obj = json.loads(line)
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: malformed JSON ({exc.msg}); each line is one query object") from None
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
    if mass is not None and (isinstance(mass, bool) or not isinstance(mass, (int, float))):
        raise InputError(f"{where}: mass must be a number of kilograms, got {mass!r}")
    start = obj["start"]
    T_start = parse_pose(start, f"{where}: start") if isinstance(start, str) else pose_from_json(start, f"{where}: start")
    return Query(id=obj.get("id"), T_world_start=T_start, goals=goals, strategy=strategy,
                 mass=None if mass is None else float(mass))


def answer_line(session, number: int, line: str, strategy: str = "auto", mass: float | None = None,
                seed: int = 0, what: str = "--queries") -> dict:
    """The answer of line ``number`` (from 1): the plan's JSON, ``no_plan`` or ``error``, with the line's ``"id"``.

    ``strategy`` and ``mass`` are the command's flags, used where the line gives none; the
    query is planned with ``seed``, so its answer is the one-query command's.
    """
    where = f"{what}: line {number}"
    qid = query_id(line)
    try:
        query = parse_query(line, where)
        plan = session.plan(query.T_world_start, query.goals, query.strategy or strategy,
                            mass if query.mass is None else query.mass, seed)
    except NoSolution as exc:
        return {"id": qid, "status": "no_plan", "reason": exc.reason}
    except InputError as exc:
        return {"id": qid, "status": "error", "error": str(exc) if where in str(exc) else f"{where}: {exc}"}
    return {"id": qid, **plan.to_json()}


def answer_queries(session, lines: Iterable[str], strategy: str = "auto", mass: float | None = None,
                   seed: int = 0, processes: int = 1, what: str = "--queries") -> Iterator[dict]:
    """The answers of every non-blank line, in input order (see :func:`answer_line`), each as soon as it and the
    lines before it are answered.

    ``processes`` > 1 answers queries side by side in that many processes forked from this
    one, each with the loaded session (so nothing is loaded again) solving its own IK; the
    answers are the same (they depend on the query and the seed alone).
    """
    numbered = ((number, line) for number, line in enumerate(lines, 1) if line.strip())
    if processes <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        for number, line in numbered:
            yield answer_line(session, number, line, strategy, mass, seed, what)
        return
    global _forked
    _forked = (session, strategy, mass, seed, what)
    with multiprocessing.get_context("fork").Pool(processes) as pool:
        yield from pool.imap(_answer_forked, numbered, chunksize=1)


_forked: tuple | None = None   # (session, strategy, mass, seed, what) of the batch, inherited by the forked workers


def _answer_forked(item: tuple[int, str]) -> dict:
    session, strategy, mass, seed, what = _forked
    return answer_line(session, item[0], item[1], strategy, mass, seed, what)

"""Batch queries of ``plan-pickplace`` (docs/contract.md, "Batch queries"): JSON Lines in, one answer a line out.

Each line is ``{"id", "start", "goal" (a pose or a list of goal candidates), "strategy",
"mass", "time_limit"}``, only ``start`` and ``goal`` required (read by :mod:`dualarm_cli.contract.query`).
:func:`answer_queries` answers them in input order on one
:class:`~dualarm_cli.planning.pickplace.PickPlaceSession` (databases, scene, robot and IK pool
loaded once): the plan, the ``no_plan`` object, or ``{"status": "error"}`` for a bad line, each
with the line's ``id``. A bad line never stops the batch.
"""

from __future__ import annotations

import multiprocessing
from typing import Any, Iterable, Iterator, Mapping

from ..contract.query import parse_query, query_id
from ..errors import InputError, NoSolution


def answer_line(session, number: int, line: str, strategy: str = "auto", mass: float | None = None,
                seed: int = 0, what: str = "--queries", options: Mapping[str, Any] = {}) -> dict:
    """The answer of line ``number`` (from 1): the plan's JSON, ``no_plan`` or ``error``, with the line's ``"id"``.

    ``strategy`` and ``mass`` are the command's flags, used where the line gives none; the
    query is planned with ``seed``, so its answer is the one-query command's; ``options``
    are the command's other flags of :meth:`PickPlaceSession.plan` (``initial_q``,
    ``postures_only``, ``time_limit``: the line's ``time_limit`` overrides it), and
    ``progress``: None, or ``progress(label)`` making the line's progress reporter (with ``close()``).
    """
    where = f"{what}: line {number}"
    qid = query_id(line)
    flags = dict(options)
    reporter = None
    try:
        query = parse_query(line, where)
        if query.time_limit is not None:
            flags["time_limit"] = query.time_limit
        make = flags.pop("progress", None)
        reporter = None if make is None else make(f"{where}{'' if qid is None else f' ({qid})'}: ")
        plan = session.plan(query.T_world_start, query.goals, query.strategy or strategy,
                            mass if query.mass is None else query.mass, seed, progress=reporter, **flags)
    except NoSolution as exc:
        return {"id": qid, **exc.to_json()}
    except InputError as exc:
        return {"id": qid, "status": "error", "error": str(exc) if where in str(exc) else f"{where}: {exc}"}
    finally:
        if reporter is not None:
            reporter.close()
    return {"id": qid, **plan.to_json()}


def answer_queries(session, lines: Iterable[str], strategy: str = "auto", mass: float | None = None,
                   seed: int = 0, processes: int = 1, what: str = "--queries",
                   options: Mapping[str, Any] = {}) -> Iterator[dict]:
    """The answers of every non-blank line, in input order (see :func:`answer_line`), each as soon as it and the
    lines before it are answered.

    ``processes`` > 1 answers queries side by side in that many processes forked from this
    one, each with the loaded session (so nothing is loaded again) solving its own IK; the
    answers are the same (they depend on the query and the seed alone).
    """
    numbered = ((number, line) for number, line in enumerate(lines, 1) if line.strip())
    if processes <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        for number, line in numbered:
            yield answer_line(session, number, line, strategy, mass, seed, what, options)
        return
    global _forked
    _forked = (session, strategy, mass, seed, what, options)
    with multiprocessing.get_context("fork").Pool(processes) as pool:
        yield from pool.imap(_answer_forked, numbered, chunksize=1)


_forked: tuple | None = None   # (session, strategy, mass, seed, what, options) of the batch, inherited by the workers


def _answer_forked(item: tuple[int, str]) -> dict:
    session, strategy, mass, seed, what, options = _forked
    return answer_line(session, item[0], item[1], strategy, mass, seed, what, options)

"""One goal candidate's plan on the manipulation graph: the payload decides the holds, the strategy the picks tried.

:func:`plan_manipulation` is the graph's entry point (``planning.pickplace`` calls it per goal
candidate of a :class:`~.query.Query`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ...errors import InputError, NoSolution
from ...io.robotfile import SIDES
from ...params import GraphParams, MotionParams
from .postures import PostureResult, PostureSearch
from .query import Query, QueryClock
from .search import ManipulationGraph
from .strategy import JOIN, Strategy


def plan_manipulation(postures: PostureSearch, query: Query, candidate: int = 0, params: GraphParams = GraphParams(),
                      motion=None, max_grasp_changes: int | None = None, motion_params: MotionParams = MotionParams(),
                      clock: QueryClock | None = None, trace=None) -> PostureResult:
    """The cheapest plan of ``query.strategy`` from its start to goal candidate ``candidate``; :class:`NoSolution` if none.

    ``strategy``: ``auto`` (any grasp changes, at most ``max_grasp_changes``, default
    ``params.max_grasp_changes``), ``right``/``left``/``both`` (no change) or a sequence of
    grasp changes joined by ``+`` (forced). ``query.mass`` (kg; default the database's) decides,
    against the robot description's ``payload_kg`` per arm, whether one arm may carry the
    object: heavier objects go with both hands, each within its payload. ``auto`` tries
    one-hand picks first and two-handed picks when they find no plan (or the object is too
    heavy for one arm). ``motion``: a motion planner (``edge(before, after, contact)``) and
    ``motion_params`` its parameters, see :class:`~.search.ManipulationGraph`. ``clock``: the
    query's timing and deadline (default: a new one with ``query.time_limit``). ``trace``: a
    :class:`~.trace.SearchTrace` the search records what it evaluates into (``dualarm show --graph``).
    """
    plan = Strategy.parse(query.strategy, params.max_grasp_changes if max_grasp_changes is None else max_grasp_changes)
    mass = float(postures.mesh.mass if query.mass is None else query.mass)
    if not np.isfinite(mass) or mass <= 0:
        raise InputError(f"--mass {mass}: must be a positive number of kilograms")
    payload = float(postures.robot.spec.payload_kg)
    clock = QueryClock(query.time_limit) if clock is None else clock
    clock.report(stage=f"IK at the start and the goal{f' (goal candidate {candidate})' if candidate else ''}")
    current = postures.query(query.T_world_start, query.goals[candidate].T_world_object, query.contact_of(candidate),
                          query.seed, clock)
    if mass > 2 * payload:
        raise NoSolution(f"stage payload: the object's {mass:g} kg exceed the {2 * payload:g} kg both arms carry "
                         f"together (payload_kg {payload:g} per arm in the robot description)")
    heavy = mass > payload
    if heavy and plan.holding in SIDES:
        raise NoSolution(f"stage payload: the object's {mass:g} kg exceed the {payload:g} kg payload of one arm "
                         f"(payload_kg in the robot description), so --strategy {plan.text} cannot carry it; "
                         "use --strategy both or auto")
    if plan.sequence is None and not heavy:
        # one arm carries this object: a second hand joining to carry along only adds its motions, so auto
        # lets a joining hand take over (a handover) but not carry along; forced sequences may say join
        plan = replace(plan, excluded=(JOIN,))
    if plan.holding is not None:
        attempts = [(plan.holding,)]
    elif heavy:
        attempts = [("both",)]
    else:
        attempts = [SIDES, ("both",)]
    graph = ManipulationGraph(current, plan, mass, params, query.seed, motion, motion_params, query.q_initial,
                              trace)
    if not all(any(len(graph.tables.reach(side, state).grasp) for side in SIDES) for state in (current.start, current.goal)):
        raise NoSolution(*_why(graph))     # no hand holds the object at one end: no path, whatever the edges
    for picks in attempts:
        result = graph.search(picks)
        if result is not None:
            return result
        if graph.out_of_budget is not None:
            break                     # the time limit or the motion budget: no other picks tried
    reason, details = _why(graph)
    if heavy:
        reason += f" (the object's {mass:g} kg exceed one arm's {payload:g} kg payload: only two-handed holds count)"
    raise NoSolution(reason, details)


def _why(graph: ManipulationGraph) -> tuple[str, dict]:
    """The short reason of a failed search and its ``details`` (``{"stages": [...]}``)."""
    short, stages = graph.reason()
    return short, {"stages": stages}

"""Joint-space paths on OMPL (the ``ompl`` 2.x wheel): RRT-Connect (or another of :data:`PLANNERS` by name; RRT-Connect
measured best here, bench/README.md) and OMPL's path simplifier.

The state space is the box of the moving joints' limits; the validity checker is a
:class:`~.validity.SegmentCheck` (the robot layer's collision checker). OMPL's planner
checks a motion between two states with :class:`_MotionValidator`, which samples the
straight line every ``planner_step`` rad and checks all samples in one batched call. The
simplified path is then checked by :meth:`~.validity.SegmentCheck.motion` without a step
(every point of it keeps the margins: docs/clearance.md); a path that fails is planned again
with a planner step a quarter as long, then ``sweep_step``. The straight line from start to
goal is checked first: when it is free, it is the path.

OMPL's random numbers are seeded before every query (``ompl.util.RNG.setSeed``), and the
simplifier runs a fixed number of steps rather than for a time, so the same seed gives the
same path.
"""

from __future__ import annotations

import time

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from .records import MotionFailure, OutOfTime
from .validity import SegmentCheck

ou.setLogLevel(ou.LogLevel.LOG_NONE)   # OMPL's own messages go to stdout; failures are raised instead


class _MotionValidator(ob.MotionValidator):
    """OMPL's motion checks by a function of two states (a joint line sampled and checked in one batch)."""

    def __init__(self, si: ob.SpaceInformation, motion_valid):
        super().__init__(si)
        self.motion_valid = motion_valid

    def checkMotion(self, s1, s2) -> bool:
        return self.motion_valid(s1, s2)


PLANNERS = ("RRTConnect", "KPIECE1", "BKPIECE1", "LBKPIECE1", "PRM", "RRT")   # those the ompl wheel exposes


def plan_path(check: SegmentCheck, q_start: np.ndarray, q_goal: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              time_limit: float, seed: int, planner_step: float, sweep_step: float, stage: str,
              planner: str = "RRTConnect", deadline: float | None = None) -> tuple[np.ndarray, bool]:
    """A collision-free polyline ``(K, n)`` of the active joints from ``q_start`` to ``q_goal`` (n,), rad,
    and whether OMPL planned it (False: the straight line was free).

    :class:`MotionFailure` naming ``stage`` when the start or the goal collides or OMPL finds
    no path within ``time_limit`` seconds (each attempt, cut to what is left until
    ``deadline``, ``time.perf_counter()`` s: :class:`OutOfTime` once nothing is).
    """
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    for what, q in (("start", q_start), ("goal", q_goal)):
        if check.states(q[None])[0]:
            raise MotionFailure(stage, f"the {what} configuration of the path is in collision "
                                       f"({', '.join(check.colliding_pairs(q)[:4])})")
    line = np.stack([q_start, q_goal])
    if check.motion(line).free:
        return line, False
    for step in (planner_step, planner_step / 4, sweep_step):
        left = np.inf if deadline is None else deadline - time.perf_counter()
        if left <= 0:
            raise OutOfTime(stage, "the query's time limit ran out while its path was planned")
        try:
            path = ompl_path(check, q_start, q_goal, lower, upper, min(time_limit, left), seed, step, stage, planner)
        except MotionFailure:
            if left < time_limit:    # cut short by the deadline: no verdict on the path
                raise OutOfTime(stage, "the query's time limit ran out while its path was planned") from None
            raise
        if check.motion(path).free:
            return path, True
    raise MotionFailure(stage, "OMPL's paths kept failing the continuous check (docs/clearance.md)")


def ompl_path(check: SegmentCheck, q_start, q_goal, lower, upper, time_limit: float, seed: int, step: float,
              stage: str, planner: str = "RRTConnect") -> np.ndarray:
    """OMPL's ``planner`` (a name of :data:`PLANNERS`) from ``q_start`` to ``q_goal``, simplified; motions checked every
    ``step`` rad. :class:`MotionFailure` naming ``stage`` when it finds no exact path within ``time_limit`` s."""
    return solve_box(lambda q: not check.states(q[None])[0],
                     lambda a, b: check.motion(np.stack([a, b]), step).free,
                     q_start, q_goal, np.minimum(lower, np.minimum(q_start, q_goal)),
                     np.maximum(upper, np.maximum(q_start, q_goal)), time_limit, seed, stage, planner,
                     lambda: f"{check.checks} configurations checked")


def solve_box(valid, motion_valid, x_start, x_goal, lo, hi, time_limit: float, seed: int, stage: str,
              planner: str = "RRTConnect", counted=lambda: "") -> np.ndarray:
    """OMPL's ``planner`` in the box ``[lo, hi]`` (n,) from ``x_start`` to ``x_goal``, simplified: a path ``(K, n)``.

    ``valid(x)`` judges a state (n,), ``motion_valid(a, b)`` the straight motion between two
    valid states. :class:`MotionFailure` naming ``stage`` when no exact path is found within
    ``time_limit`` s (``counted()`` says what was checked).
    """
    n = len(x_start)
    ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)     # OMPL ignores 0
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]) if hi[i] > lo[i] else float(lo[i]) + 1e-9)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)

    def vector(state) -> np.ndarray:
        return np.array([state[i] for i in range(n)])

    si.setStateValidityChecker(lambda state: bool(valid(vector(state))))
    si.setMotionValidator(_MotionValidator(si, lambda a, b: bool(motion_valid(vector(a), vector(b)))))
    si.setup()
    setup = og.SimpleSetup(si)
    start, goal = space.allocState(), space.allocState()
    for i in range(n):
        start[i], goal[i] = float(x_start[i]), float(x_goal[i])
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(getattr(og, planner)(si))
    solved = setup.solve(float(time_limit))
    if not setup.haveExactSolutionPath():
        what = counted()
        raise MotionFailure(stage, f"OMPL's {planner} found no collision-free path within {time_limit:g} s "
                                   f"({solved}){'; ' + what if what else ''}")
    path = setup.getSolutionPath()
    og.PathSimplifier(si).simplifyMax(path)
    return np.array([vector(path.getState(k)) for k in range(path.getStateCount())])

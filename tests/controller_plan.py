"""Plans with velocities and accelerations beside their rows, for the export and controller tests.

:func:`with_rates` takes the hand-built plan of ``check_motion_plan.py`` (each segment a smoothstep
``q = qa + (3u^2 - 2u^3)(qb - qa)``, ``u = (t - t0) / T``) and writes the profile's own derivatives
``qd = 6u(1 - u)(qb - qa) / T`` and ``qdd = (6 - 12u)(qb - qa) / T^2`` with every row, and the control period: the
form of issue 22's plans, timed here independently of the planner.
"""

from __future__ import annotations

import copy

import numpy as np

from check_motion_plan import PERIOD


def smoothstep_rates(t, q) -> tuple[np.ndarray, np.ndarray]:
    """The smoothstep's velocities and accelerations (K, nq) at the rows ``q`` (K, nq) at times ``t`` (K,) s."""
    t, q = np.asarray(t, float), np.asarray(q, float)
    T, dq = t[-1] - t[0], q[-1] - q[0]
    u = ((t - t[0]) / T)[:, None]
    return 6 * u * (1 - u) * dq / T, (6 - 12 * u) * dq / T ** 2


def with_rates(plan: dict, accelerations: bool = True) -> dict:
    """A copy of ``plan`` whose segments record ``qd`` (and ``qdd``) and whose motion its ``control_period``."""
    out = copy.deepcopy(plan)
    out["motion"]["control_period"] = PERIOD
    for seg in out["motion"]["segments"]:
        qd, qdd = smoothstep_rates(seg["t"], seg["q"])
        seg["qd"] = qd.tolist()
        if accelerations:
            seg["qdd"] = qdd.tolist()
    return out


def joined_rows(plan: dict, key: str = "q") -> np.ndarray:
    """The motion's rows of ``key`` over all segments, a boundary row the next segment repeats written once."""
    rows, last_t = [], None
    for seg in plan["motion"]["segments"]:
        start = 1 if last_t is not None and abs(seg["t"][0] - last_t) <= 1e-9 else 0
        rows += seg[key][start:]
        last_t = seg["t"][-1]
    return np.array(rows, dtype=float)

"""A plan's motion as one trajectory a controller takes: rows with velocities and accelerations, and its resampling.

The rows of every segment are joined into one table (a boundary row that two segments share is written once).
A plan that records ``qd`` and ``qdd`` with its rows gives them; a plan that records positions only (made before
the motion recorded velocities) gets them derived from its rows (:func:`~dualarm_cli.interpolation.derive_rates`). Between rows the
trajectory is the piecewise polynomial a ROS ``joint_trajectory_controller`` makes of such points: the cubic
Hermite of positions and velocities, or the quintic one when accelerations are recorded too (docs/export.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BPoly

from ..errors import InputError
from ..interpolation import controller_spline, derive_rates

SAME_TIME = 1e-9          # s: two times this close are one instant (a shared boundary row, a row on the grid)


@dataclass(frozen=True)
class Trajectory:
    """Rows of a whole motion: ``t`` (N,) s rising strictly, ``q``, ``qd``, ``qdd`` (N, nq) in rad (m), rad/s,
    rad/s^2 by ``joint_names``; ``segment`` (N,) the segment each row belongs to (a shared boundary row: the
    earlier one); ``quintic``: the plan recorded accelerations, so the controller interpolates with them;
    ``derived``: the velocities and accelerations were derived from the rows."""

    joint_names: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    segment: np.ndarray
    quintic: bool
    derived: bool

    def spline(self) -> BPoly:
        """The controller's interpolation between rows: Hermite of (q, qd) or (q, qd, qdd) at every row."""
        return controller_spline(self.t, self.q, self.qd, self.qdd if self.quintic else None)


def _rates(item: dict, key: str, shape: tuple, where: str) -> np.ndarray | None:
    if key not in item:
        return None
    try:
        values = np.array(item[key], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}.{key}: expected rows of numbers like q") from None
    if values.shape != shape or not np.all(np.isfinite(values)):
        raise InputError(f"{where}.{key}: expected {shape[0]} rows of {shape[1]} finite numbers (the shape of q), "
                         f"got shape {values.shape}")
    return values


def trajectory_from_motion(motion, items: list) -> Trajectory:
    """Join a :class:`~dualarm_cli.motion.records.Motion` (its segments' ``t``, ``q``) and the segments' JSON
    ``items`` (for ``qd`` and ``qdd`` when recorded) into one :class:`Trajectory`."""
    given = ["qd" in item for item in items]
    if any(given) and not all(given):
        raise InputError(f"plan: motion.segments[{given.index(not given[0])}]: some segments record qd and others "
                         "do not; a motion records velocities with every row or with none")
    quintic = all("qdd" in item for item in items) and bool(items)
    t, q, qd, qdd, owner = [], [], [], [], []
    for i, (seg, item) in enumerate(zip(motion.segments, items)):
        where = f"plan: motion.segments[{i}]"
        v = _rates(item, "qd", seg.q.shape, where)
        a = _rates(item, "qdd", seg.q.shape, where)
        if v is None:
            v, a = derive_rates(seg.t, seg.q)
        elif a is None:
            a = np.gradient(v, seg.t, axis=0) if len(seg.t) > 1 else np.zeros_like(v)
        start = 1 if t and abs(seg.t[0] - t[-1][-1]) <= SAME_TIME else 0
        t.append(seg.t[start:])
        for out, values in ((q, seg.q), (qd, v), (qdd, a)):
            out.append(values[start:])
        owner.append(np.full(len(seg.t) - start, i))
    if sum(len(x) for x in t) < 2:
        raise InputError("plan: the motion is one row; there is nothing for a controller to execute")
    return Trajectory(tuple(motion.joint_names), np.concatenate(t), np.vstack(q), np.vstack(qd), np.vstack(qdd),
                      np.concatenate(owner), quintic, not all(given))


@dataclass(frozen=True)
class Samples:
    """A fixed-rate table: ``t`` (M,) s at ``k * period`` from 0, ``q``, ``qd``, ``qdd`` (M, nq); ``segment`` (M,)."""

    period: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    segment: np.ndarray


def resample(traj: Trajectory, period: float) -> Samples:
    """The trajectory at ``k * period`` s, k = 0, 1, ... up to the first time at or past its end.

    A sample that falls on a row (within 1 ns) is that row exactly; between rows it is the controller's spline
    and its derivatives. Past the last row the robot rests at the last row (a motion ends at rest), so the
    table keeps its fixed rate to the end.
    """
    end = traj.t[-1]
    n = int(np.ceil((end - traj.t[0]) / period - SAME_TIME)) + 1
    times = traj.t[0] + np.arange(n) * period
    spline = traj.spline()
    q, qd, qdd = spline(times), spline.derivative(1)(times), spline.derivative(2)(times)
    row = np.clip(np.searchsorted(traj.t, times - SAME_TIME), 0, len(traj.t) - 1)
    on = np.abs(traj.t[row] - times) <= SAME_TIME
    q[on], qd[on], qdd[on] = traj.q[row[on]], traj.qd[row[on]], traj.qdd[row[on]]
    past = times > end + SAME_TIME
    if past.any():
        if np.max(np.abs(traj.qd[-1])) > 1e-9:
            raise InputError(f"plan: the motion ends moving (velocity {np.max(np.abs(traj.qd[-1])):.3g}); a motion a "
                             "controller takes ends at rest")
        q[past], qd[past], qdd[past] = traj.q[-1], 0.0, 0.0
    segment = traj.segment[np.clip(np.searchsorted(traj.t, times, side="right") - 1, 0, len(traj.t) - 1)]
    return Samples(period, times, q, qd, qdd, segment)

"""Time-optimal timing of a joint-space polyline with TOPP-RA (``toppra``).

:func:`parameterize`: a natural cubic spline through the rows (against their cumulative joint
distance) that TOPP-RA parameterizes under the joints' velocity limits (URDF) and acceleration
limits (robot description), both scaled by ``limit_scale``, at rest at both ends.
:func:`sample`: that parameterization's positions, velocities and accelerations every control
period, its clock stretched to a whole number of periods (the rows a controller takes; the
scheduler, :mod:`.schedule`, re-validates them). :func:`time_polyline`: a segment's own timing,
its rows at TOPP-RA's grid on the checked polyline (the planned durations the graph weighs edges
with); velocities and accelerations measured on the rows by finite differences, the clock
stretched by the ratio where one exceeds its limit.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import toppra
import toppra.algorithm as algo
import toppra.constraint as constraint
from toppra.parametrizer import ParametrizeConstAccel

from .validity import densify

logging.getLogger("toppra").setLevel(logging.WARNING)

_LIMIT_WINDOW = 3  # rows either side of a row clipped into a position limit whose rates are the rows' own
_NO_LIMIT = 1e6   # joints without an acceleration limit (none moves here)


def row_rates(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocities ``(K-1, n)`` between rows and accelerations ``(K-2, n)`` at inner rows, by finite differences."""
    dt = np.diff(t)
    v = np.diff(q, axis=0) / dt[:, None]
    a = np.diff(v, axis=0) / (0.5 * (dt[:-1] + dt[1:]))[:, None] if len(v) > 1 else np.zeros((0, q.shape[1]))
    return v, a


@dataclass(frozen=True)
class Parameterization:
    """TOPP-RA's time-optimal parameterization of a polyline's spline: ``trajectory(t, order)`` gives the moving
    columns' positions, velocities (order 1) or accelerations (order 2) at times ``t`` (M,) s from 0 to ``duration``;
    ``q0`` (n,) the configuration (the columns that do not move keep it), ``moving`` (n,) bool, ``knots`` (K,) the
    times the spline passes the polyline's vertices (the rows given, duplicates dropped), ``rows`` (K, n) them."""

    trajectory: ParametrizeConstAccel
    q0: np.ndarray
    moving: np.ndarray
    knots: np.ndarray
    rows: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.knots[-1])


def parameterize(rows: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, limit_scale: float = 0.95,
                 subdivide: int = 1) -> Parameterization:
    """TOPP-RA over the natural cubic spline through ``rows`` (K, n) against their cumulative joint distance, at rest
    at both ends, under ``limit_scale`` of the velocity and acceleration limits; its grid the rows, each interval
    cut into ``subdivide`` (TOPP-RA holds the limits at its grid points only)."""
    q = np.asarray(rows, float)
    q = q[np.concatenate([[True], np.abs(np.diff(q, axis=0)).max(axis=1) > 1e-12])]
    if len(q) < 2:
        raise ValueError("a motion segment needs two distinct configurations")
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    moving = np.abs(q - q[0]).max(axis=0) > 0
    a_lim = np.where(np.isfinite(a_max), a_max, _NO_LIMIT) * limit_scale
    path = toppra.SplineInterpolator(s, q[:, moving], bc_type="natural")
    grid = np.interp(np.arange((len(s) - 1) * subdivide + 1) / subdivide, np.arange(len(s)), s)
    problem = algo.TOPPRA([constraint.JointVelocityConstraint(v_max[moving] * limit_scale),
                           constraint.JointAccelerationConstraint(a_lim[moving])],
                          path, gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = problem.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise ValueError("TOPP-RA found no parameterization")
    sd = np.maximum(sd, 0.0)
    mean = 0.5 * (sd[:-1] + sd[1:])
    at_grid = np.concatenate([[0.0], np.cumsum(np.diff(grid) / np.maximum(mean, 1e-9))])
    return Parameterization(ParametrizeConstAccel(path, grid, sd), q[0].copy(), moving, at_grid[::subdivide], q)


def sample(timed: Parameterization, period: float, v_max: np.ndarray, a_max: np.ndarray,
           ticks: int | None = None, bounds: tuple[np.ndarray, np.ndarray] | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:
    """Rows of ``timed`` every ``period`` s, its clock stretched to a whole number of periods (at least ``ticks``):
    ``q``, ``qd``, ``qdd`` (N + 1, n), the number of periods ``N`` and the stretch ``r`` >= 1 (time t of the rows is
    time t / r of the parameterization: velocities scale by 1 / r, accelerations by 1 / r^2). The last row is the
    polyline's last vertex exactly; with ``bounds`` (lower, upper (n,)) the rows are clipped into them (the spline
    rings past a position limit the rows reach, by less than 1 mrad). Where the rows' own finite differences or the sampled rates exceed the limits
    (the constant path acceleration of TOPP-RA holds them at its grid only), the clock is stretched further."""
    a_lim = np.where(np.isfinite(a_max), a_max, _NO_LIMIT)
    n = max(1, int(np.ceil(timed.duration / period - 1e-9)), ticks or 1)
    for _ in range(8):
        r = n * period / timed.duration
        tau = np.minimum(np.arange(n + 1) * (period / r), timed.duration)
        q, qd, qdd = (np.tile(timed.q0, (n + 1, 1)) for _ in range(3))
        qd[:], qdd[:] = 0.0, 0.0
        for order, out, scale in ((0, q, 1.0), (1, qd, 1.0 / r), (2, qdd, 1.0 / r ** 2)):
            out[:, timed.moving] = timed.trajectory(tau, order) * scale
        q[-1] = timed.rows[-1]
        if bounds is not None:        # the spline may ring past a limit the rows reach (a finger opened fully)
            held = (q < bounds[0]) | (q > bounds[1])
            if held.any():
                q = np.clip(q, *bounds)
                _rest_at_limits(q, qd, qdd, held, period)
        qd[[0, -1]] = 0.0
        v, a = row_rates(np.arange(n + 1) * period, q)
        # accelerations over the limit stretch the clock by their ratio, not its square root: where the rows were
        # clipped into a position limit their finite differences shrink only as 1 / r
        ratio = max(float(np.max(np.abs(qd) / v_max)), float(np.max(np.abs(v) / v_max, initial=0.0)),
                    float(np.max(np.abs(qdd) / a_lim)), float(np.max(np.abs(a) / a_lim, initial=0.0)))
        if ratio <= 1.0:
            return q, qd, qdd, n, r
        n = int(np.ceil(n * ratio * 1.01))
    raise ValueError("the sampled rows exceed the limits however slowly they are timed")


def _rest_at_limits(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, held: np.ndarray, period: float) -> None:
    """Rates (in place) that agree with rows ``q`` (N, n) clipped into a position limit where ``held``: at those rows
    and ``_LIMIT_WINDOW`` rows either side the rows' central differences, the clipped rows at rest. With the spline's rates there a
    controller's Hermite curve through the rows swings past the limit and accelerates at up to 2.6 times its limit;
    with a velocity at a clipped row it dips past the limit between two of them."""
    near = held.copy()
    for _ in range(_LIMIT_WINDOW):
        grown = near.copy()
        grown[1:] |= near[:-1]
        grown[:-1] |= near[1:]
        near = grown
    v = np.gradient(q, period, axis=0)
    a = np.zeros_like(q)
    a[1:-1] = (q[2:] - 2 * q[1:-1] + q[:-2]) / period ** 2
    qd[near], qdd[near] = v[near], a[near]
    qd[held] = 0.0


def time_polyline(waypoints: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, grid_step: float,
                  limit_scale: float = 0.95, min_rows: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``t`` (K,) s from 0 and ``q`` (K, n) of the polyline ``waypoints`` (M, n), at rest at both ends."""
    q = densify(np.asarray(waypoints, float), grid_step)
    keep = np.concatenate([[True], np.abs(np.diff(q, axis=0)).max(axis=1) > 1e-12])
    q = q[keep]
    if len(q) < 2:
        raise ValueError("a motion segment needs two distinct configurations")
    if len(q) < min_rows:
        q = densify(q, np.inf, min_pieces=int(np.ceil((min_rows - 1) / (len(q) - 1))))
    timed = parameterize(q, v_max, a_max, limit_scale)
    t = timed.knots
    a_lim = np.where(np.isfinite(a_max), a_max, _NO_LIMIT) * limit_scale
    v, a = row_rates(t, q)
    ratio = max(1.0, float(np.max(np.abs(v) / v_max)) / limit_scale,
                float(np.sqrt(np.max(np.abs(a) / a_lim, initial=0.0))))
    return t * ratio, q

"""Time-optimal timing of a joint-space polyline with TOPP-RA (``toppra``), rows at TOPP-RA's grid.

The polyline (already collision-checked) is resampled so that no joint moves more than
``grid_step`` between rows; a cubic spline through those rows (zero velocity at both ends)
is the path TOPP-RA parameterizes under the joints' velocity limits (URDF) and
acceleration limits (robot description), both scaled by ``limit_scale``, with the rows'
path positions as its grid. Each row gets the time TOPP-RA reaches it, so the rows lie
exactly on the checked polyline and the robot moves straight between them. Velocities and
accelerations are then measured on the rows themselves (finite differences, as a
controller replaying them sees them); if any exceeds its limit the clock is stretched by
the ratio, which scales velocities by 1/r and accelerations by 1/r^2.
"""

from __future__ import annotations

import logging

import numpy as np
import toppra
import toppra.algorithm as algo
import toppra.constraint as constraint

from .validity import densify

logging.getLogger("toppra").setLevel(logging.WARNING)

_NO_LIMIT = 1e6   # joints without an acceleration limit (none moves here)


def row_rates(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocities ``(K-1, n)`` between rows and accelerations ``(K-2, n)`` at inner rows, by finite differences."""
    dt = np.diff(t)
    v = np.diff(q, axis=0) / dt[:, None]
    a = np.diff(v, axis=0) / (0.5 * (dt[:-1] + dt[1:]))[:, None] if len(v) > 1 else np.zeros((0, q.shape[1]))
    return v, a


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
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    moving = np.abs(q - q[0]).max(axis=0) > 0
    a_lim = np.where(np.isfinite(a_max), a_max, _NO_LIMIT) * limit_scale
    path = toppra.SplineInterpolator(s, q[:, moving], bc_type="clamped")
    problem = algo.TOPPRA([constraint.JointVelocityConstraint(v_max[moving] * limit_scale),
                           constraint.JointAccelerationConstraint(a_lim[moving])],
                          path, gridpoints=s, solver_wrapper="seidel")
    _, sd, _ = problem.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise ValueError("TOPP-RA found no parameterization")
    mean = 0.5 * (sd[:-1] + sd[1:])
    t = np.concatenate([[0.0], np.cumsum(np.diff(s) / np.maximum(mean, 1e-9))])
    v, a = row_rates(t, q)
    ratio = max(1.0, float(np.max(np.abs(v) / v_max)) / limit_scale,
                float(np.sqrt(np.max(np.abs(a) / a_lim, initial=0.0))))
    return t * ratio, q

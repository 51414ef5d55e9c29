"""Time-optimal timing of a joint-space polyline with TOPP-RA (``toppra``).

:func:`parameterize`: TOPP-RA over :func:`path_through` the rows (against their cumulative joint distance: the
natural cubic spline, each joint that would ring past one of its limits a monotone PCHIP cubic instead, so the path
keeps every limit its rows keep) under the joints' velocity limits (URDF) and acceleration limits (robot
description), both scaled by ``limit_scale``, at rest at both ends.
:func:`sample`: that parameterization's positions, velocities and accelerations every control
period, its clock stretched to a whole number of periods (the rows a controller takes; the
scheduler, :mod:`.schedule`, re-validates them). :func:`time_polyline`: a segment's own timing,
its rows at TOPP-RA's grid on the checked polyline (the planned durations the graph weighs edges
with); velocities and accelerations measured on the rows by finite differences, the clock
stretched by the ratio where one exceeds its limit.
"""

from __future__ import annotations

import logging
import sys
import types
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@contextmanager
def _without_pyplot():
    """Within: ``import matplotlib.pyplot`` gives an empty stand-in, unless matplotlib is imported already. toppra
    imports pyplot at import for its plotting helpers only, which the motion layer never calls: 0.4-0.6 s of CPU of
    a process's first motion query (measured). The stand-in leaves ``sys.modules`` after, so a later import of
    matplotlib (``dualarm show``'s filmstrips) loads the real one."""
    names = ("matplotlib", "matplotlib.pyplot")
    if any(n in sys.modules for n in names):
        yield
        return
    sys.modules.update({n: types.ModuleType(n) for n in names})
    try:
        yield
    finally:
        for n in names:
            del sys.modules[n]


with _without_pyplot():
    import toppra.algorithm as algo  # noqa: E402
    import toppra.constraint as constraint  # noqa: E402
    from toppra.interpolator import AbstractGeometricPath  # noqa: E402
    from toppra.parametrizer import ParametrizeConstAccel  # noqa: E402
from scipy.interpolate import CubicSpline, PchipInterpolator, PPoly  # noqa: E402

from .validity import densify  # noqa: E402

logging.getLogger("toppra").setLevel(logging.WARNING)

_BEFORE_VERTEX = 1e-3  # a grid point this share of an interval before each inner vertex of the path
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


class Path(AbstractGeometricPath):
    """TOPP-RA's geometric path over a scipy piecewise polynomial ``poly`` of the path parameter ``s`` (K,) (values
    (K, m)): positions, first and second derivatives by ``path(s, order)``; ``smooth``: its second derivative is
    continuous at the vertices ``s`` too."""

    def __init__(self, s: np.ndarray, poly, smooth: bool = True):
        self.s, self.poly, self.smooth = s, poly, smooth
        self.derivatives = (poly, poly.derivative(), poly.derivative(2))

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        return self.derivatives[order](path_positions)

    @property
    def dof(self) -> int:
        return int(self.poly(self.s[:1]).shape[1])

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self.s[0], self.s[-1]])


def path_through(s: np.ndarray, q: np.ndarray, lower: np.ndarray | None = None,
                 upper: np.ndarray | None = None) -> Path:
    """The path through the vertices ``q`` (K, m) at ``s`` (K,), joint by joint: the natural cubic spline (smooth,
    C2: a straight run of vertices stays a straight line), except for a joint whose natural spline leaves its limits
    ``lower``/``upper`` (m,) between two vertices (it rings past a limit a vertex reaches): that joint's monotone cubic
    (PCHIP), which stays between its values at every two consecutive vertices. So the path never leaves the limits
    its vertices keep (docs/motion.md, "Timing with TOPP-RA", for the measured choice)."""
    natural = CubicSpline(s, q, axis=0, bc_type="natural")
    if lower is None or len(s) < 3:
        return Path(s, natural)
    low, high = spline_range(natural, s)
    ring = (low < lower) | (high > upper)
    if not ring.any():
        return Path(s, natural)
    c = natural.c.copy()
    c[..., ring] = PchipInterpolator(s, q[:, ring], axis=0).c
    return Path(s, PPoly(c, s), smooth=False)


def spline_range(poly: PPoly, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each column's smallest and largest value (m,) of the cubic ``poly`` over ``[s[0], s[-1]]``: at the vertices and
    where its derivative vanishes inside an interval (the roots of each piece's quadratic)."""
    d = poly.c.shape[0] - 1 - np.arange(poly.c.shape[0])[:, None, None]
    a, b, c = (poly.c[:-1] * d[:-1])                     # the derivative 3 a u^2 + 2 b u + c, u from the piece's start
    h = np.diff(s)[:, None]
    disc = np.sqrt(np.maximum(b ** 2 - 4 * a * c, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = [np.where(a != 0, (-b + sign * disc) / (2 * a), np.where(b != 0, -c / b, 0.0)) for sign in (1, -1)]
    values = [poly(s)]
    for u in roots:
        u = np.clip(np.nan_to_num(u), 0.0, h)
        values.append(np.sum([poly.c[k] * u ** (3 - k) for k in range(4)], axis=0))
    values = np.vstack(values)
    return values.min(axis=0), values.max(axis=0)


def parameterize(rows: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, limit_scale: float = 0.95,
                 subdivide: int = 1, bounds: tuple[np.ndarray, np.ndarray] | None = None) -> Parameterization:
    """TOPP-RA over :func:`path_through` ``rows`` (K, n) against their cumulative joint distance (within the joint
    limits ``bounds``, lower and upper (n,), where given), at rest at both ends, under ``limit_scale`` of the velocity
    and acceleration limits; its grid the rows, each interval cut into ``subdivide`` (TOPP-RA holds the limits at
    its grid points only)."""
    q = np.asarray(rows, float)
    q = q[np.concatenate([[True], np.abs(np.diff(q, axis=0)).max(axis=1) > 1e-12])]
    if len(q) < 2:
        raise ValueError("a motion segment needs two distinct configurations")
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    moving = np.abs(q - q[0]).max(axis=0) > 0
    a_lim = np.where(np.isfinite(a_max), a_max, _NO_LIMIT) * limit_scale
    path = path_through(s, q[:, moving], *(b[moving] for b in bounds or ()))
    grid = np.interp(np.arange((len(s) - 1) * subdivide + 1) / subdivide, np.arange(len(s)), s)
    if not path.smooth:   # and just before each inner vertex, where a PCHIP joint's second derivative jumps:
        # TOPP-RA holds the limits at each grid point with the second derivative on its right only
        grid = np.sort(np.concatenate([grid, s[1:-1] - _BEFORE_VERTEX * np.diff(s)[:-1]]))
    problem = algo.TOPPRA(list(_constraints(tuple(v_max[moving] * limit_scale), tuple(a_lim[moving]))),
                          path, gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = problem.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise ValueError("TOPP-RA found no parameterization")
    sd = np.maximum(sd, 0.0)
    mean = 0.5 * (sd[:-1] + sd[1:])
    at_grid = np.concatenate([[0.0], np.cumsum(np.diff(grid) / np.maximum(mean, 1e-9))])
    vertices = np.searchsorted(grid, s)
    return Parameterization(ParametrizeConstAccel(path, grid, sd), q[0].copy(), moving, at_grid[vertices], q)


@lru_cache(maxsize=64)
def _constraints(v_lim: tuple[float, ...], a_lim: tuple[float, ...]) -> tuple:
    """TOPP-RA's joint velocity and acceleration constraints of these limits (rad/s, rad/s^2 a joint), kept: they
    are the same few sets of limits every time (an arm, a hand), TOPP-RA does not change them, and making one formats
    its limits into a description (a third of a short segment's timing, measured)."""
    return (constraint.JointVelocityConstraint(np.array(v_lim)), constraint.JointAccelerationConstraint(np.array(a_lim)))


def sample(timed: Parameterization, period: float, v_max: np.ndarray, a_max: np.ndarray,
           ticks: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:
    """Rows of ``timed`` every ``period`` s, its clock stretched to a whole number of periods (at least ``ticks``):
    ``q``, ``qd``, ``qdd`` (N + 1, n), the number of periods ``N`` and the stretch ``r`` >= 1 (time t of the rows is
    time t / r of the parameterization: velocities scale by 1 / r, accelerations by 1 / r^2). The last row is the
    polyline's last vertex exactly; every row is a point of the path (within the limits it was built in). The first
    and last rows are at rest, velocity and acceleration 0: the controller holds still there (with the
    deceleration's value at the last row, a controller's quintic into the next, still row swings past it by a h^2 / 58,
    1.6 um of a finger closed on a part; the quintic into the last row then peaks at 1.37 times the deceleration,
    below the peaks elsewhere). Where the
    rows' own finite differences or the sampled rates exceed the limits (the constant path acceleration of TOPP-RA
    holds them at its grid only), the clock is stretched further."""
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
        qd[[0, -1]], qdd[[0, -1]] = 0.0, 0.0      # at rest, held: see the doc
        v, a = row_rates(np.arange(n + 1) * period, q)
        # velocities scale by 1 / r, accelerations by 1 / r^2: a stretch of the clock by this ratio brings both in
        ratio = max(float(np.max(np.abs(qd) / v_max)), float(np.max(np.abs(v) / v_max, initial=0.0)),
                    float(np.sqrt(np.max(np.abs(qdd) / a_lim))), float(np.sqrt(np.max(np.abs(a) / a_lim, initial=0.0))))
        if ratio <= 1.0:
            return q, qd, qdd, n, r
        n = int(np.ceil(n * ratio * 1.01))
    raise ValueError("the sampled rows exceed the limits however slowly they are timed")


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

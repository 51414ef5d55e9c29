"""The interpolation a ROS 2 ``joint_trajectory_controller`` makes of trajectory points (pure numpy/scipy).

Between two consecutive points the controller moves on the lowest-order polynomial that matches what the points
carry at both ends: a straight line of positions only, the cubic Hermite polynomial of positions and velocities,
the quintic one of positions, velocities and accelerations. ``dualarm export`` samples this curve, ``dualarm
check`` judges it (``controller.*``) and ``dualarm simulate --trajectory`` servos the robot along it: one
implementation for the three (docs/export.md, "Between rows"). :func:`derive_rates`: the velocities and
accelerations such points carry for rows recorded as positions only, the same for export and check.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BPoly, CubicSpline, PPoly


def controller_spline(t: np.ndarray, q: np.ndarray, qd: np.ndarray | None = None,
                      qdd: np.ndarray | None = None) -> BPoly:
    """The controller's curve through points at times ``t`` (N,) s, rising strictly, with positions ``q`` (N, n):
    linear without ``qd``, cubic Hermite with velocities ``qd`` (N, n), quintic with accelerations ``qdd`` (N, n)
    too (``qdd`` without ``qd`` is ignored, as the controller ignores accelerations without velocities). A
    ``scipy.interpolate.BPoly`` of ``(n,)`` values; ``.derivative(k)`` gives its rates."""
    orders = [np.asarray(q, float)]
    if qd is not None:
        orders.append(np.asarray(qd, float))
        if qdd is not None:
            orders.append(np.asarray(qdd, float))
    return BPoly.from_derivatives(np.asarray(t, float), np.stack(orders, axis=1))


def derive_rates(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and accelerations ``(K, nq)`` at the rows of one segment recorded as positions only, ``t`` (K,) s.

    Such a plan starts and ends every segment at rest (docs/motion.md) and says nothing of its velocities between;
    they are those of the clamped cubic spline through the segment's rows (``scipy.interpolate.CubicSpline``, zero
    velocity at both ends): the one curve through the rows whose accelerations are continuous, so the cubic
    Hermite a controller makes of these points is that spline itself. The accelerations are the spline's.
    """
    if len(t) < 2:
        return np.zeros_like(q), np.zeros_like(q)
    spline = CubicSpline(t, q, axis=0, bc_type="clamped")
    return spline(t, 1), spline(t, 2)


def interpolation_name(velocities: bool, accelerations: bool) -> str:
    """``linear``, ``cubic`` or ``quintic``: what :func:`controller_spline` makes of points with these fields."""
    return "quintic" if velocities and accelerations else "cubic" if velocities else "linear"


class PointEvaluator:
    """Positions, velocities and accelerations of a :func:`controller_spline` at one time at a time, fast: the pieces
    of the curve and of its two derivatives in the power basis (``scipy.interpolate.PPoly``), stacked, so that one
    time costs one dot product, where scipy's own calls cost tens of microseconds each (a physics step asks every
    1 ms)."""

    def __init__(self, spline: BPoly):
        self.x = spline.x
        pieces = [PPoly.from_bernstein_basis(spline.derivative(k) if k else spline).c for k in range(3)]
        order = pieces[0].shape[0]
        self.n = pieces[0].shape[2]
        # (order, pieces, 3 n): each derivative's coefficients, highest power first, zero-padded to the curve's order
        self.c = np.concatenate([np.pad(c, ((order - len(c), 0), (0, 0), (0, 0))) for c in pieces], axis=2)
        self.powers = np.arange(order - 1, -1, -1)

    def __call__(self, u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i = min(max(int(np.searchsorted(self.x, u, side="right")) - 1, 0), len(self.x) - 2)
        values = (u - self.x[i]) ** self.powers @ self.c[:, i, :]
        return values[:self.n], values[self.n:2 * self.n], values[2 * self.n:]

"""The claims about what a controller executes (``controller.*``; docs/check.md, "The controller's trajectory").

A ROS ``joint_trajectory_controller`` given points with positions and velocities moves between them on the cubic
Hermite polynomial of those (quintic with accelerations too), not on the straight lines of the contract. This
module builds that trajectory from the motion's rows, with the ``qd`` (and ``qdd``) the plan records or, for a
plan that records none, with the velocities ``dualarm export`` derives (:func:`~dualarm_cli.interpolation.derive_rates`), and judges it with
the claims of the rows: positions, velocities and accelerations within their limits, the fingers of a holding hand
at its jaw width, and the sweep's collisions and clearance classes (:func:`.motion.sweep` along the curve).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..interpolation import controller_spline, derive_rates
from .cell import Cell, Tally
from .clearance import SegmentClearance
from .motion import sweep

RATE_POINTS = 16              # velocities and accelerations are evaluated at this many + 1 points of each interval


class Curve:
    """The controller's trajectory through every row of the motion (a boundary row two segments share counted once):
    ``t`` (N,) s, ``owner`` (N,) the segment of each row, ``spline`` the Hermite interpolation, ``speed`` and
    ``accel`` (N - 1, nq) bounds on each joint's |velocity| and |acceleration| over each interval (the largest
    Bernstein coefficient of the derivative: a Bernstein polynomial lies in the hull of its coefficients)."""

    def __init__(self, segments, rows, column):
        t, q, qd, qdd, owner = [], [], [], [], []
        self.derived = any(s.qd is None for s in segments)
        self.quintic = not self.derived and all(s.qdd is not None for s in segments)
        for i, (seg, rows_i) in enumerate(zip(segments, rows)):
            if self.derived:
                v = derive_rates(np.asarray(seg.t, float), rows_i)[0]
                a = np.zeros_like(v)                   # not sent: the controller interpolates cubically
            else:
                v = np.asarray(seg.qd)[:, column]
                a = np.asarray(seg.qdd)[:, column] if seg.qdd is not None else np.zeros_like(v)
            start = 1 if t and abs(seg.t[0] - t[-1][-1]) <= 1e-9 else 0
            for out, values in ((t, np.asarray(seg.t, float)), (q, rows_i), (qd, v), (qdd, a)):
                out.append(values[start:])
            owner.append(np.full(len(seg.t) - start, i))
        self.t, self.owner = np.concatenate(t), np.concatenate(owner)
        self.starts = [float(seg.t[0]) for seg in segments]
        self.spline = controller_spline(self.t, np.vstack(q), np.vstack(qd), np.vstack(qdd) if self.quintic else None)
        self.velocity = self.spline.derivative()
        self.speed = np.max(np.abs(self.velocity.c), axis=0)
        self.accel = np.max(np.abs(self.spline.derivative(2).c), axis=0)
        self.clearance = functools.partial(CurveClearance, self)
        self.fingers: list = []           # (segment, t, side, mm) where a holding hand's fingers leave the jaw width
        self.limits: list = []            # (segment, t, joint, value) outside its position limits

    def knots(self, i: int) -> np.ndarray:
        """The rows that bound segment ``i``'s intervals: the row before its first own row, then its own rows."""
        own = np.flatnonzero(self.owner == i)
        if not len(own):                  # one row, shared with the segment before: the row at its start
            return np.array([min(int(np.searchsorted(self.t, self.starts[i] - 1e-9)), len(self.t) - 1)])
        return np.concatenate([[own[0] - 1], own]) if own[0] > 0 else own

    def swept(self, i: int, step: float) -> list:
        """Segment ``i``'s configurations ``(q, t)`` along the curve: its first row, then each interval in equal times
        so that no joint moves more than ``step`` (by the speed bound) from one to the next."""
        k = self.knots(i)
        times = [self.t[k[:1]]]
        for a, b in zip(k[:-1], k[1:]):
            dt = self.t[b] - self.t[a]
            n = max(1, math.ceil(float(np.max(self.speed[a]) * dt / step)))
            times.append(self.t[a] + dt * np.arange(1, n + 1) / n)
        times = np.concatenate(times)
        return list(zip(self.spline(times), times))

    def travel(self, ta: float, tb: float) -> np.ndarray:
        """A bound on how far each joint moves (nq,) between ``ta`` and ``tb`` within one interval: the integral of
        its speed, which is at most the interval's speed bound, and at most the larger speed at the two ends plus
        the interval's acceleration bound times half the time (so the bound shrinks with the piece where the
        curve comes to rest)."""
        k = int(np.clip(np.searchsorted(self.t, (ta + tb) / 2) - 1, 0, len(self.speed) - 1))
        dt = abs(tb - ta)
        ends = np.maximum(np.abs(self.velocity(ta)), np.abs(self.velocity(tb)))
        return np.minimum(self.speed[k], ends + self.accel[k] * dt / 2) * dt

    def visit(self, cell: Cell, tally: Tally, i: int, swept: list) -> None:
        """Positions within their limits and a holding hand's fingers at its jaw width at the swept configurations."""
        robot, params, seg = cell.robot, cell.params, cell.doc.motion.segments[i]
        Q = np.array([s[0] for s in swept])
        out = (Q < robot.lower - params.limit_slack) | (Q > robot.upper + params.limit_slack)
        for k, j in zip(*np.nonzero(out)):
            self.limits.append((i, float(swept[k][1]), robot.names[j], float(Q[k, j])))
        for side, grasp in seg.holding.items():
            g = robot.spec.arms[side].gripper
            off = np.abs(Q[:, robot.finger_index[side]] - (g.finger_offset + g.finger_per_width * grasp.width))
            for k in np.flatnonzero(np.any(off > params.finger_slack, axis=1)):
                self.fingers.append((i, float(swept[k][1]), side, float(np.max(off[k])) * 1000))


class CurveClearance(SegmentClearance):
    """The clearance pass along the curve: a piece's joint travel is bounded by the curve's speed, and a piece is
    halved at the curve's configuration halfway in time."""

    def __init__(self, curve: Curve, *args):
        super().__init__(*args)
        self.curve = curve

    def _step(self, ea, eb) -> np.ndarray:
        return self.curve.travel(ea[1], eb[1])

    def _middle(self, ea, eb) -> tuple[np.ndarray, float]:
        t = (ea[1] + eb[1]) / 2
        return self.curve.spline(t), t


def _rate_claims(cell: Cell, tally: Tally, curve: Curve) -> None:
    """Velocities within their limits (+ ``rate_slack``) and accelerations within ``controller_peak`` times theirs,
    at ``RATE_POINTS`` + 1 points of every interval (its ends just inside, where the accelerations of the two
    polynomials meeting there differ); a note gives the accelerations' peak over the limits."""
    robot, params = cell.robot, cell.params
    t = curve.t
    u = np.linspace(1e-9, 1 - 1e-9, RATE_POINTS + 1)
    times = (t[:-1, None] + np.diff(t)[:, None] * u[None]).ravel()
    owner = np.repeat(curve.owner[1:], len(u))
    for order, limit, allowed, claim, verb, source in (
            (1, robot.velocity, 1.0, "controller.velocity", "moves", "URDF"),
            (2, robot.acceleration, params.controller_peak, "controller.acceleration", "accelerates",
             "[acceleration_limits]")):
        if limit is None or len(times) == 0:
            continue
        values = curve.spline.derivative(order)(times)
        ratio = np.abs(values) / limit
        k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        tally.claim(ratio[k, j] <= allowed * (1.0 + params.rate_slack), claim,
                    f"{robot.names[j]} {verb} at {abs(values[k, j]):.4g} at t = {times[k]:.4f} s under the controller's "
                    f"interpolation, {ratio[k, j]:.3g} times its limit {limit[j]:.4g} ({source}; at most {allowed:g} "
                    "times)", segment=int(owner[k]))
        if order == 2:
            tally.notes.append(f"under the controller's interpolation the accelerations peak at {ratio[k, j]:.3g} "
                               f"times the limit ({robot.names[j]}, t = {times[k]:.4f} s); allowed: "
                               f"{allowed:g} times, the peak of interpolating a trajectory within its limits")


def check_controller(cell: Cell, tally: Tally, rows: list, column: list) -> None:
    """Every ``controller.*`` claim on the motion's rows ``rows`` (per segment, (K, nq) in the check robot's joint
    order; ``column`` maps it to the document's columns)."""
    segments = cell.doc.motion.segments
    times = np.unique(np.concatenate([np.asarray(s.t, float) for s in segments]))
    rising = all(np.all(np.diff(s.t) > 0) for s in segments) and \
        all(b.t[0] >= a.t[-1] for a, b in zip(segments[:-1], segments[1:]))
    if len(times) < 2 or not rising:
        tally.notes.append("the controller's claims were not judged: they need at least two rows at rising times "
                           "(motion.time)")
        return
    curve = Curve(segments, rows, column)
    how = "quintic (positions, velocities, accelerations)" if curve.quintic else "cubic (positions and velocities)"
    tally.notes.append(f"the controller's trajectory: {how} Hermite interpolation between the rows, as a ROS "
                       "joint_trajectory_controller moves through the points `dualarm export` sends")
    if curve.derived:
        tally.notes.append("the plan records no velocities (qd): the controller's points were given the velocities "
                           "`dualarm export` derives from the rows (docs/export.md)")
    _rate_claims(cell, tally, curve)
    sweep(cell, tally, segments, rows, curve, "controller")
    for claim, found, what in (("controller.joint_limits", curve.limits, "{2} is {3:.6g}, outside its URDF limits"),
                               ("controller.fingers", curve.fingers,
                                "the {2} fingers are {3:.3f} mm from the jaw width they hold")):
        detail = (f"{len(found)} swept configurations; first at t = {found[0][1]:.4f} s: " + what.format(*found[0])) \
            if found else ""
        tally.claim(not found, claim, detail, segment=found[0][0] if found else None)

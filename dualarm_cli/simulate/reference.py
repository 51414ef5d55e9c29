"""The reference trajectory of a plan's motion, reconstructed from its rows (pure numpy).

The planner times each segment with TOPP-RA (dualarm_cli/motion/timing.py): the rows are the grid of a path
parameter ``s`` (the rows' cumulative joint-space distance), and between two grid points the path acceleration
is constant, so ``s_{k+1} - s_k = (sd_k + sd_{k+1}) / 2 * (t_{k+1} - t_k)``. From rest at the segment's first
row (``sd_0 = 0``) that recursion gives the path speed at every row; between rows the robot moves on the
straight line with ``s`` quadratic in time. Nothing overshoots: every position lies on the piece between two
rows. A segment whose recursion does not come back to rest within tolerance (a plan not timed that way) falls
back to constant speed between rows (piecewise linear in time) and is counted as such.

A motion whose rows carry their velocities and accelerations (``qd``, ``qdd``: rows at a control period,
sampled from TOPP-RA's parameterization) is followed as recorded: positions on the straight line between rows
(the contract's), velocities and accelerations interpolated linearly between the rows' own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Reference:
    """Pieces on one clock: piece ``k`` from ``t[k]`` to ``t[k + 1]`` goes from ``q[k]`` along ``dq[k]`` (unit
    path per unit ``s``) with path speed ``sd[k]`` at its start and constant path acceleration ``sdd[k]``."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    segment: np.ndarray   # (K - 1,) the plan segment of each piece
    linear_segments: int
    qd: np.ndarray | None = None     # (K, n): the rows' recorded velocities and accelerations, when every segment
    qdd: np.ndarray | None = None    # carries them (then they are what the reference follows)

    def at(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``q``, ``qd``, ``qdd`` at ``time`` (clamped to the motion's span: at rest before and after it)."""
        if time <= self.t[0]:
            return self.q[0].copy(), np.zeros(self.q.shape[1]), np.zeros(self.q.shape[1])
        if time >= self.t[-1]:
            return self.q[-1].copy(), np.zeros(self.q.shape[1]), np.zeros(self.q.shape[1])
        k = int(np.searchsorted(self.t, time, side="right")) - 1
        tau = time - self.t[k]
        if self.qd is not None:
            u = tau / (self.t[k + 1] - self.t[k])
            return ((1 - u) * self.q[k] + u * self.q[k + 1], (1 - u) * self.qd[k] + u * self.qd[k + 1],
                    (1 - u) * self.qdd[k] + u * self.qdd[k + 1])
        s = self.sd[k] * tau + 0.5 * self.sdd[k] * tau * tau
        speed = self.sd[k] + self.sdd[k] * tau
        return self.q[k] + self.dq[k] * s, self.dq[k] * speed, self.dq[k] * self.sdd[k]

    def segment_at(self, time: float) -> int:
        """Index of the plan segment running at ``time`` (the first before, the last after the motion)."""
        k = int(np.searchsorted(self.t, time, side="right")) - 1
        return int(self.segment[min(max(k, 0), len(self.segment) - 1)])


def path_speeds(t: np.ndarray, q: np.ndarray, tol: float = 1e-3) -> tuple[np.ndarray, bool]:
    """Path speeds ``sd`` (K,) at the rows of one segment by the constant-acceleration recursion, and whether it
    held (every speed >= 0 and back at rest at the last row, within ``tol`` of the largest speed)."""
    ds = np.linalg.norm(np.diff(q, axis=0), axis=1)
    dt = np.diff(t)
    sd = np.zeros(len(t))
    for k in range(len(dt)):
        sd[k + 1] = 2.0 * ds[k] / dt[k] - sd[k]
    scale = max(float(sd.max(initial=0.0)), 1e-12)
    ok = bool(sd.min(initial=0.0) >= -tol * scale and abs(sd[-1]) <= tol * scale)
    return np.maximum(sd, 0.0), ok


def reconstruct(segments: list[tuple]) -> Reference:
    """The :class:`Reference` of a motion's segments, each ``(t (K,), q (K, n))`` or ``(t, q, qd, qdd)``;
    consecutive segments share their boundary row."""
    if segments and all(len(seg) == 4 for seg in segments):
        return _recorded(segments)
    ts, qs, dqs, sds, sdds, segs = [], [], [], [], [], []
    linear = 0
    for index, (t, q) in enumerate(segments):
        t, q = np.asarray(t, float), np.asarray(q, float)
        if len(t) < 2:
            continue
        ds = np.linalg.norm(np.diff(q, axis=0), axis=1)
        dt = np.diff(t)
        sd, ok = path_speeds(t, q)
        if not ok:
            linear += 1
            sd = np.concatenate([ds / dt, [0.0]])
            sdd = np.zeros(len(dt))
            start = sd[:-1]
        else:
            sdd = (sd[1:] - sd[:-1]) / dt
            start = sd[:-1]
        unit = np.diff(q, axis=0) / np.where(ds > 0, ds, 1.0)[:, None]
        ts.append(t[:-1])
        qs.append(q[:-1])
        dqs.append(unit)
        sds.append(start)
        sdds.append(sdd)
        segs.append(np.full(len(dt), index))
    last_t, last_q = segments[-1]
    return Reference(t=np.concatenate(ts + [[float(last_t[-1])]]), q=np.vstack(qs + [np.asarray(last_q, float)[-1:]]),
                     dq=np.vstack(dqs), sd=np.concatenate(sds), sdd=np.concatenate(sdds),
                     segment=np.concatenate(segs), linear_segments=linear)


def _recorded(segments: list[tuple]) -> Reference:
    """The :class:`Reference` of segments that carry their rows' velocities and accelerations."""
    t, q, qd, qdd, seg = [], [], [], [], []
    for index, (ts, qs, qds, qdds) in enumerate(segments):
        first = 0 if not t else 1                       # the boundary row the previous segment ended with
        t.append(np.asarray(ts, float)[first:])
        for out, rows in ((q, qs), (qd, qds), (qdd, qdds)):
            out.append(np.asarray(rows, float)[first:])
        seg.append(np.full(len(ts) - 1, index))
    q_all = np.vstack(q)
    zero = np.zeros((len(q_all) - 1, q_all.shape[1]))
    return Reference(t=np.concatenate(t), q=q_all, dq=zero, sd=zero[:, 0], sdd=zero[:, 0], segment=np.concatenate(seg),
                     linear_segments=0, qd=np.vstack(qd), qdd=np.vstack(qdd))

"""The compiled inner loop of :func:`dualarm_cli.robot.ik.solve_ik` (numba; see docs/robot.md for why).

One target at a time, one seed at a time: forward kinematics and Jacobian along the chain,
the error twist, a Levenberg-Marquardt step from a 6x6 Cholesky solve, joint limits clamped.
Random restarts draw from a counter-based generator (splitmix64) keyed by (seed, target
index, restart), so a target's result never depends on the batch it is solved in.
"""

from __future__ import annotations

import numba
import numpy as np


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@numba.njit(cache=True)
def _mix(z):
    """splitmix64's output function: a 64-bit hash of a 64-bit state."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True)
def random_seed(out, seed, target, restart, lo, hi):
    """Fill ``out`` (n,) with joint values uniform in [lo, hi), a pure function of (seed, target, restart)."""
    state = _mix(_mix(_mix(seed + _GOLDEN) ^ np.uint64(target)) ^ np.uint64(restart))
    for i in range(out.shape[0]):
        state = state + _GOLDEN
        u = np.float64(_mix(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)
        out[i] = lo[i] + u * (hi[i] - lo[i])


@numba.njit(cache=True)
def solve_batch(R0, p0, axis, B, C, R_tool, p_tool, lower, upper, sample_lo, sample_hi,
                R_target, p_target, q_first, skip, seed, index0, restarts,
                tol_p, tol_r, max_iter, error_damping, damping, max_step, stall_ratio):
    """Arrays as in :class:`~dualarm_cli.robot.kinematics.Chain`; returns q, ok, pos_err, rot_err, seeds used.

    Target ``k`` starts from ``q_first[k]``, then from random seeds numbered ``index0 + k``.
    """
    N, n = q_first.shape
    S = restarts + 1
    q_out = q_first.copy()
    ok = np.zeros(N, np.bool_)
    pos_err = np.full(N, np.inf)
    rot_err = np.full(N, np.inf)
    used = np.zeros(N, np.int64)
    q = np.empty(n)
    J = np.empty((6, n))
    e = np.empty(6)
    A = np.empty((6, 6))
    y = np.empty(6)
    R = np.empty((3, 3))
    Rn = np.empty((3, 3))
    L = np.empty((3, 3))
    p = np.empty(3)
    zs = np.empty((n, 3))
    os = np.empty((n, 3))
    pt = np.empty(3)
    for k in range(N):
        if skip[k]:
            continue
        for s in range(S):
            used[k] = s + 1
            if s == 0:
                q[:] = q_first[k]
            else:
                random_seed(q, seed, index0 + k, s, sample_lo, sample_hi)
            E_check = np.inf
            for it in range(max_iter + 1):
                # forward kinematics, keeping each joint's world axis and origin
                for a in range(3):
                    p[a] = 0.0
                    for b in range(3):
                        R[a, b] = 1.0 if a == b else 0.0
                for i in range(n):
                    si, ci = np.sin(q[i]), 1.0 - np.cos(q[i])
                    for a in range(3):
                        p[a] += R[a, 0] * p0[i, 0] + R[a, 1] * p0[i, 1] + R[a, 2] * p0[i, 2]
                    for a in range(3):
                        for b in range(3):
                            L[a, b] = R0[i, a, b] + si * B[i, a, b] + ci * C[i, a, b]
                    for a in range(3):
                        for b in range(3):
                            Rn[a, b] = R[a, 0] * L[0, b] + R[a, 1] * L[1, b] + R[a, 2] * L[2, b]
                    R[:, :] = Rn
                    for a in range(3):
                        zs[i, a] = R[a, 0] * axis[i, 0] + R[a, 1] * axis[i, 1] + R[a, 2] * axis[i, 2]
                        os[i, a] = p[a]
                for a in range(3):
                    pt[a] = p[a] + R[a, 0] * p_tool[0] + R[a, 1] * p_tool[1] + R[a, 2] * p_tool[2]
                for a in range(3):
                    for b in range(3):
                        Rn[a, b] = R[a, 0] * R_tool[0, b] + R[a, 1] * R_tool[1, b] + R[a, 2] * R_tool[2, b]
                # error twist: position, then rotation vector of R_target @ R^T
                for a in range(3):
                    e[a] = p_target[k, a] - pt[a]
                for a in range(3):
                    for b in range(3):
                        L[a, b] = (R_target[k, a, 0] * Rn[b, 0] + R_target[k, a, 1] * Rn[b, 1]
                                   + R_target[k, a, 2] * Rn[b, 2])
                vx, vy, vz = 0.5 * (L[2, 1] - L[1, 2]), 0.5 * (L[0, 2] - L[2, 0]), 0.5 * (L[1, 0] - L[0, 1])
                sin = np.sqrt(vx * vx + vy * vy + vz * vz)
                cos = 0.5 * (L[0, 0] + L[1, 1] + L[2, 2] - 1.0)
                if sin > 1e-12 or cos > 0.0:
                    scale = np.arctan2(sin, cos) / sin if sin > 1e-12 else 1.0
                    e[3], e[4], e[5] = vx * scale, vy * scale, vz * scale
                else:
                    # a half turn: L = 2 a a^T - I, so a is the column of (L + I) / 2 with the largest diagonal
                    c = 0
                    if L[1, 1] > L[c, c]:
                        c = 1
                    if L[2, 2] > L[c, c]:
                        c = 2
                    ax = 0.25 * (L[0, c] + L[c, 0])
                    ay = 0.25 * (L[1, c] + L[c, 1])
                    az = 0.25 * (L[2, c] + L[c, 2])
                    if c == 0:
                        ax = 0.5 * (L[0, 0] + 1.0)
                    elif c == 1:
                        ay = 0.5 * (L[1, 1] + 1.0)
                    else:
                        az = 0.5 * (L[2, 2] + 1.0)
                    norm = np.sqrt(ax * ax + ay * ay + az * az)
                    e[3], e[4], e[5] = np.pi * ax / norm, np.pi * ay / norm, np.pi * az / norm
                pe = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
                re = np.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
                if pe <= tol_p and re <= tol_r:
                    ok[k] = True
                    break
                E = 0.5 * (pe * pe + re * re)
                if it == max_iter or (it > 0 and it % 10 == 0 and E > stall_ratio * E_check):
                    break
                if it % 10 == 0:
                    E_check = E
                # Jacobian in world axes at the tool origin
                for i in range(n):
                    dx, dy, dz = pt[0] - os[i, 0], pt[1] - os[i, 1], pt[2] - os[i, 2]
                    J[0, i] = zs[i, 1] * dz - zs[i, 2] * dy
                    J[1, i] = zs[i, 2] * dx - zs[i, 0] * dz
                    J[2, i] = zs[i, 0] * dy - zs[i, 1] * dx
                    J[3, i], J[4, i], J[5, i] = zs[i, 0], zs[i, 1], zs[i, 2]
                # (J J^T + lambda I) y = e by Cholesky, then dq = J^T y
                for a in range(6):
                    for b in range(a + 1):
                        acc = 0.0
                        for i in range(n):
                            acc += J[a, i] * J[b, i]
                        A[a, b] = acc
                    A[a, a] += error_damping * E + damping
                for a in range(6):
                    for b in range(a + 1):
                        acc = A[a, b]
                        for c in range(b):
                            acc -= A[a, c] * A[b, c]
                        if a == b:
                            A[a, a] = np.sqrt(acc)
                        else:
                            A[a, b] = acc / A[b, b]
                for a in range(6):
                    acc = e[a]
                    for c in range(a):
                        acc -= A[a, c] * y[c]
                    y[a] = acc / A[a, a]
                for a in range(5, -1, -1):
                    acc = y[a]
                    for c in range(a + 1, 6):
                        acc -= A[c, a] * y[c]
                    y[a] = acc / A[a, a]
                big = 0.0
                for i in range(n):
                    d = 0.0
                    for a in range(6):
                        d += J[a, i] * y[a]
                    J[0, i] = d
                    big = max(big, abs(d))
                f = min(1.0, max_step / big) if big > 0.0 else 1.0
                for i in range(n):
                    q[i] = min(max(q[i] + f * J[0, i], lower[i]), upper[i])
            q_out[k] = q
            pos_err[k], rot_err[k] = pe, re
            if ok[k]:
                break
    return q_out, ok, pos_err, rot_err, used

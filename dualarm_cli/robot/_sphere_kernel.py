"""The compiled loops of the sphere screen (:mod:`dualarm_cli.robot.screen`), numba, in the IK kernel's style.

:func:`joint_poses` is the forward kinematics of the robot's joint tree (revolute and prismatic
joints about any axis), as pinocchio's ``forwardKinematics``; :func:`screen` judges ``N``
configurations: for each, every pair of the list must be proved at least its margin apart, first
by the two geometries' bounding spheres, then sphere by sphere (or sphere by distance field for a
fixture); the first pair not proved makes the configuration "maybe" (False) and ends its loop.
Spheres are kept struct-of-arrays (``cx``, ``cy``, ``cz``, ``r``), so the innermost loop, one
sphere against all spheres of the other geometry, is a branch-free minimum that LLVM vectorises.
"""

from __future__ import annotations

import numba
import numpy as np

from .kinematics import PRISMATIC, REVOLUTE


@numba.njit(cache=True)
def joint_poses(q, parent, q_index, kind, axis, R_place, p_place, R, p):
    """World rotations ``R`` (J, 3, 3) and origins ``p`` (J, 3) of joints 1..J-1 (joint 0: the world) at ``q``.

    Joint ``j``: ``T[j] = T[parent[j]] @ (R_place[j], p_place[j]) @ motion``, the motion a rotation by
    ``q[q_index[j]]`` about the unit ``axis[j]`` (``kind`` REVOLUTE) or a translation along it (PRISMATIC).
    """
    for a in range(3):
        p[0, a] = 0.0
        for b in range(3):
            R[0, a, b] = 1.0 if a == b else 0.0
    L = np.empty((3, 3))
    t = np.empty(3)
    for j in range(1, parent.shape[0]):
        i = parent[j]
        x, y, z = axis[j, 0], axis[j, 1], axis[j, 2]
        v = q[q_index[j]]
        for a in range(3):
            t[a] = p_place[j, a]
        if kind[j] == REVOLUTE:
            s, c = np.sin(v), np.cos(v)
            u = 1.0 - c
            M00, M01, M02 = c + u * x * x, u * x * y - s * z, u * x * z + s * y
            M10, M11, M12 = u * x * y + s * z, c + u * y * y, u * y * z - s * x
            M20, M21, M22 = u * x * z - s * y, u * y * z + s * x, c + u * z * z
            for a in range(3):
                P0, P1, P2 = R_place[j, a, 0], R_place[j, a, 1], R_place[j, a, 2]
                L[a, 0] = P0 * M00 + P1 * M10 + P2 * M20
                L[a, 1] = P0 * M01 + P1 * M11 + P2 * M21
                L[a, 2] = P0 * M02 + P1 * M12 + P2 * M22
        else:
            for a in range(3):
                for b in range(3):
                    L[a, b] = R_place[j, a, b]
            if kind[j] == PRISMATIC:
                for a in range(3):
                    t[a] += v * (L[a, 0] * x + L[a, 1] * y + L[a, 2] * z)
        for a in range(3):
            p[j, a] = p[i, a] + R[i, a, 0] * t[0] + R[i, a, 1] * t[1] + R[i, a, 2] * t[2]
            for b in range(3):
                R[j, a, b] = R[i, a, 0] * L[0, b] + R[i, a, 1] * L[1, b] + R[i, a, 2] * L[2, b]


@numba.njit(cache=True)
def _place(g, joint, R, p, start, cx, cy, cz, wx, wy, wz):
    """World centres of geometry ``g``'s spheres into ``wx, wy, wz`` (from their parent joint's frame)."""
    j = joint[g]
    for i in range(start[g], start[g + 1]):
        x, y, z = cx[i], cy[i], cz[i]
        wx[i] = p[j, 0] + R[j, 0, 0] * x + R[j, 0, 1] * y + R[j, 0, 2] * z
        wy[i] = p[j, 1] + R[j, 1, 0] * x + R[j, 1, 1] * y + R[j, 1, 2] * z
        wz[i] = p[j, 2] + R[j, 2, 0] * x + R[j, 2, 1] * y + R[j, 2, 2] * z


@numba.njit(cache=True)
def _field_clear(f, x, y, z, need, fR, fp, origin, spacing, shape, offset, values, lo, hi):
    """True when world point (x, y, z) is at least ``need`` from field ``f``'s geometry (distance_field.py): the
    distance to its bounding box first (no memory touched), then the grid's bound at the nearest node."""
    u = fp[f, 0] + fR[f, 0, 0] * x + fR[f, 0, 1] * y + fR[f, 0, 2] * z
    v = fp[f, 1] + fR[f, 1, 0] * x + fR[f, 1, 1] * y + fR[f, 1, 2] * z
    w = fp[f, 2] + fR[f, 2, 0] * x + fR[f, 2, 1] * y + fR[f, 2, 2] * z
    bu = max(0.0, max(lo[f, 0] - u, u - hi[f, 0]))
    bv = max(0.0, max(lo[f, 1] - v, v - hi[f, 1]))
    bw = max(0.0, max(lo[f, 2] - w, w - hi[f, 2]))
    if bu * bu + bv * bv + bw * bw >= need * need:
        return True
    h = spacing[f]
    i = min(max(np.rint((u - origin[f, 0]) / h), 0.0), shape[f, 0] - 1.0)
    j = min(max(np.rint((v - origin[f, 1]) / h), 0.0), shape[f, 1] - 1.0)
    k = min(max(np.rint((w - origin[f, 2]) / h), 0.0), shape[f, 2] - 1.0)
    du, dv, dw = u - (origin[f, 0] + h * i), v - (origin[f, 1] + h * j), w - (origin[f, 2] + h * k)
    n = offset[f] + (np.int64(i) * shape[f, 1] + np.int64(j)) * shape[f, 2] + np.int64(k)
    return values[n] - np.sqrt(du * du + dv * dv + dw * dw) >= need


@numba.njit(cache=True)
def _spheres_apart(a, b, m, start, wx, wy, wz, r, bx, by, bz, br):
    """True when every sphere of geometry ``a`` is more than ``m`` from every sphere of ``b`` (world centres)."""
    for i in range(start[a], start[a + 1]):
        x, y, z, ri = wx[i], wy[i], wz[i], r[i] + m
        dx, dy, dz = x - bx[b], y - by[b], z - bz[b]
        reach = ri + br[b]
        if dx * dx + dy * dy + dz * dz >= reach * reach:
            continue                              # this sphere clears the whole of b
        worst = np.inf
        for k in range(start[b], start[b + 1]):
            ex, ey, ez = x - wx[k], y - wy[k], z - wz[k]
            s = ri + r[k]
            worst = min(worst, ex * ex + ey * ey + ez * ez - s * s)
        if worst < 0.0:
            return False
    return True


@numba.njit(cache=True)
def _pairs_free(k, R, p, joint, start, cx, cy, cz, r, bx, by, bz, br, fitted, wx, wy, wz, placed,
                pair_a, pair_b, pair_fixture, floor, margin, fR, fp, origin, spacing, shape, offset, values, lo, hi):
    """True when every pair is proved apart by its margin at the joint poses ``R, p`` of configuration ``k``
    (a pair whose distance ``floor`` bounds at every configuration by at least its margin needs no test)."""
    for e in range(pair_a.shape[0]):
        a, m = pair_a[e], margin[e]
        if floor[e] >= m:
            continue
        if not fitted[a]:
            return False
        f = pair_fixture[e]
        if f >= 0:
            if _field_clear(f, bx[a], by[a], bz[a], br[a] + m, fR, fp, origin, spacing, shape, offset, values, lo, hi):
                continue
            if placed[a] != k:
                _place(a, joint, R, p, start, cx, cy, cz, wx, wy, wz)
                placed[a] = k
            for i in range(start[a], start[a + 1]):
                if not _field_clear(f, wx[i], wy[i], wz[i], r[i] + m, fR, fp, origin, spacing, shape, offset, values,
                                    lo, hi):
                    return False
            continue
        b = pair_b[e]
        if not fitted[b]:
            return False
        dx, dy, dz = bx[a] - bx[b], by[a] - by[b], bz[a] - bz[b]
        reach = br[a] + br[b] + m
        if dx * dx + dy * dy + dz * dz >= reach * reach:
            continue
        if placed[a] != k:
            _place(a, joint, R, p, start, cx, cy, cz, wx, wy, wz)
            placed[a] = k
        if placed[b] != k:
            _place(b, joint, R, p, start, cx, cy, cz, wx, wy, wz)
            placed[b] = k
        if not _spheres_apart(a, b, m, start, wx, wy, wz, r, bx, by, bz, br):
            return False
    return True


@numba.njit(cache=True)
def _unpack(ints, floats, values):
    """The model's arrays from the packed ``ints``, ``floats`` and ``values`` (the layout :func:`screen` documents):
    ``parent, q_index, kind, axis, R_place, p_place, joint, start, cx, cy, cz, r, bcx, bcy, bcz, br, fitted, fR, fp,
    origin, spacing, shape, offset, values, lo, hi``."""
    J, G, F = ints[0], ints[1], ints[2]
    parent, q_index, kind = ints[3:3 + J], ints[3 + J:3 + 2 * J], ints[3 + 2 * J:3 + 3 * J]
    o = 3 + 3 * J
    joint, start, fitted = ints[o:o + G], ints[o + G:o + 2 * G + 1], ints[o + 2 * G + 1:o + 3 * G + 1]
    o += 3 * G + 1
    shape, offset = ints[o:o + 3 * F].reshape((F, 3)), ints[o + 3 * F:o + 4 * F]
    S = start[G]
    axis, R_place, p_place = floats[:3 * J].reshape((J, 3)), floats[3 * J:12 * J].reshape((J, 3, 3)), \
        floats[12 * J:15 * J].reshape((J, 3))
    o = 15 * J
    cx, cy, cz, r = floats[o:o + S], floats[o + S:o + 2 * S], floats[o + 2 * S:o + 3 * S], floats[o + 3 * S:o + 4 * S]
    o += 4 * S
    bcx, bcy, bcz, br = floats[o:o + G], floats[o + G:o + 2 * G], floats[o + 2 * G:o + 3 * G], floats[o + 3 * G:o + 4 * G]
    o += 4 * G
    fR, fp = floats[o:o + 9 * F].reshape((F, 3, 3)), floats[o + 9 * F:o + 12 * F].reshape((F, 3))
    origin, spacing = floats[o + 12 * F:o + 15 * F].reshape((F, 3)), floats[o + 15 * F:o + 16 * F]
    lo, hi = floats[o + 16 * F:o + 19 * F].reshape((F, 3)), floats[o + 19 * F:o + 22 * F].reshape((F, 3))
    return (parent, q_index, kind, axis, R_place, p_place, joint, start, cx, cy, cz, r, bcx, bcy, bcz, br, fitted,
            fR, fp, origin, spacing, shape, offset, values, lo, hi)


@numba.njit(cache=True)
def screen(q, T_object, object_joint, ints, floats, values, pairs, clearance):
    """``(N,)`` bool: configuration ``k`` of ``q`` (N, nq) is proved free with clearance ``clearance[1, e]`` on every
    pair ``e``: geometries ``pairs[0, e]``, ``pairs[1, e]``, or ``pairs[0, e]`` and field ``pairs[2, e] >= 0``;
    ``clearance[0, e]`` a lower bound on the pair's distance everywhere (-inf if none).

    The model comes packed (:func:`dualarm_cli.robot.screen.pack_model`: few arguments, so a call costs little):
    ``ints`` = J, G, F, then parent, q_index, kind (J each), joint (G), start (G + 1), fitted (G), shape (3F),
    offset (F); ``floats`` = axis (3J), R_place (9J), p_place (3J), the spheres' cx, cy, cz, r (S each), the
    bounds' bcx, bcy, bcz, br (G each), the fields' fR (9F), fp (3F), origin (3F), spacing (F), lo, hi (3F each).
    Joint ``object_joint`` (when >= 0) is placed at ``T_object[k]`` (or ``T_object[0]`` for all, shape (1, 4, 4)).
    """
    model = _unpack(ints, floats, values)
    work = _workspace(model, object_joint)
    free = np.zeros(q.shape[0], np.bool_)
    T_none = np.eye(4)
    for k in range(q.shape[0]):
        _pose(q[k], T_object[min(k, T_object.shape[0] - 1)], object_joint, -1, T_none, model, work)
        free[k] = _free_at(k, model, work, pairs, clearance[0], clearance[1])
    return free


@numba.njit(cache=True)
def _workspace(model, object_joint):
    """Scratch arrays of one call: joint rotations ``R`` (J, 3, 3) and origins ``p`` (J, 3) (the object's joint last),
    world sphere centres ``wx, wy, wz``, bound centres ``bx, by, bz``, ``placed`` (which evaluation placed each)."""
    parent, cx, joint = model[0], model[8], model[6]
    J = parent.shape[0] + (1 if object_joint >= 0 else 0)
    S, G = cx.shape[0], joint.shape[0]
    return (np.empty((J, 3, 3)), np.empty((J, 3)), np.empty(S), np.empty(S), np.empty(S), np.empty(G), np.empty(G),
            np.empty(G), np.full(G, -1))


@numba.njit(cache=True)
def _pose(qk, Tk, object_joint, object_parent, T_parent_object, model, work):
    """Joint poses and bound centres at configuration ``qk``; the object's joint at ``Tk`` or, with ``object_parent``
    >= 0, at that joint's pose times ``T_parent_object`` (4, 4) (a carried object)."""
    parent, q_index, kind, axis, R_place, p_place, joint = model[0], model[1], model[2], model[3], model[4], \
        model[5], model[6]
    bcx, bcy, bcz = model[12], model[13], model[14]
    R, p, bx, by, bz = work[0], work[1], work[5], work[6], work[7]
    joint_poses(qk, parent, q_index, kind, axis, R_place, p_place, R, p)
    if object_joint >= 0:
        if object_parent >= 0:
            for a in range(3):
                p[object_joint, a] = p[object_parent, a]
                for b in range(3):
                    p[object_joint, a] += R[object_parent, a, b] * T_parent_object[b, 3]
                    R[object_joint, a, b] = R[object_parent, a, 0] * T_parent_object[0, b] + \
                        R[object_parent, a, 1] * T_parent_object[1, b] + R[object_parent, a, 2] * T_parent_object[2, b]
        else:
            for a in range(3):
                p[object_joint, a] = Tk[a, 3]
                for b in range(3):
                    R[object_joint, a, b] = Tk[a, b]
    for g in range(joint.shape[0]):
        j = joint[g]
        bx[g] = p[j, 0] + R[j, 0, 0] * bcx[g] + R[j, 0, 1] * bcy[g] + R[j, 0, 2] * bcz[g]
        by[g] = p[j, 1] + R[j, 1, 0] * bcx[g] + R[j, 1, 1] * bcy[g] + R[j, 1, 2] * bcz[g]
        bz[g] = p[j, 2] + R[j, 2, 0] * bcx[g] + R[j, 2, 1] * bcy[g] + R[j, 2, 2] * bcz[g]


@numba.njit(cache=True)
def _free_at(k, model, work, pairs, floor, margin):
    """:func:`_pairs_free` at the poses :func:`_pose` left in ``work`` (evaluation ``k``)."""
    (parent, q_index, kind, axis, R_place, p_place, joint, start, cx, cy, cz, r, bcx, bcy, bcz, br, fitted,
     fR, fp, origin, spacing, shape, offset, values, lo, hi) = model
    R, p, wx, wy, wz, bx, by, bz, placed = work
    return _pairs_free(k, R, p, joint, start, cx, cy, cz, r, bx, by, bz, br, fitted, wx, wy, wz, placed,
                       pairs[0], pairs[1], pairs[2], floor, margin, fR, fp, origin, spacing, shape, offset, values,
                       lo, hi)


@numba.njit(cache=True)
def _travel(g, j, stop, parent, q_index, kind, p, bx, by, bz, br, reach, L):
    """A bound on how far any point of geometry ``g`` (moved by joint ``j`` and its ancestors) moves, relative to joint
    ``stop`` (an ancestor of ``j``, or 0: the world), from where it is at the joint origins ``p`` while each coordinate
    ``i`` moves at most ``L[i]`` along a polyline: ``sum_j L_j (|x - o_j| + sum_{i after j} L_i reach_i)`` over the
    revolute joints ``j`` from ``j`` up to ``stop`` (``|x - o_j|`` bounded by the bounding sphere, the second term by how
    far the joints after ``j`` can move it from ``o_j`` meanwhile) plus ``L_j`` of a prismatic one."""
    total = 0.0
    after = 0.0                    # sum over the joints after this one of L_i reach_i
    while j > 0 and j != stop:
        lj = L[q_index[j]]
        if kind[j] == PRISMATIC:
            total += lj
        elif lj > 0.0:
            dx, dy, dz = bx[g] - p[j, 0], by[g] - p[j, 1], bz[g] - p[j, 2]
            total += lj * (np.sqrt(dx * dx + dy * dy + dz * dz) + br[g] + after)
        after += lj * (1.0 if kind[j] == PRISMATIC else reach[q_index[j]])
        j = parent[j]
    return total


@numba.njit(cache=True)
def _common(a, b, parent):
    """The deepest joint that joints ``a`` and ``b`` (0 or -1: the world) both descend from or are (0: the world)."""
    while a > 0:
        x = b
        while x > 0:
            if x == a:
                return a
            x = parent[x]
        a = parent[a]
    return 0


@numba.njit(cache=True)
def screen_motion(q, T_object, object_joint, object_parent, T_parent_object, ints, floats, values, pairs, clearance,
                  reach, windows):
    """``(M,)`` bool: the samples of the polyline ``q`` (M, nq) (consecutive rows joined by straight joint lines) proved
    free as :func:`screen` proves a configuration, a window of them at a time: each window of ``windows[0]`` samples
    (then, where that fails, of each smaller size of ``windows``, the last 1) is judged at its middle sample with each
    geometry's clearance grown by how far it can move within the window (:func:`_travel`, with ``reach`` (nq,) the
    checker's); proved, the whole stretch of the polyline between the window's ends keeps the clearance, so its
    samples are free. A window of one sample is :func:`screen`'s test. The object is carried by joint
    ``object_parent`` at ``T_parent_object`` (4, 4), or (``object_parent`` -1) at ``T_object`` as in :func:`screen`."""
    model = _unpack(ints, floats, values)
    work = _workspace(model, object_joint)
    parent, q_index, kind, joint, br = model[0], model[1], model[2], model[6], model[15]
    M, n, G = q.shape[0], q.shape[1], joint.shape[0]
    cum = np.zeros((M, n))                 # path length of each coordinate from the first sample
    for k in range(1, M):
        for i in range(n):
            cum[k, i] = cum[k - 1, i] + abs(q[k, i] - q[k - 1, i])
    free = np.zeros(M, np.bool_)
    P = pairs.shape[1]
    L, margin = np.zeros(n), np.empty(P)
    moved = joint.copy()                   # the joint that moves each geometry (a carried object: its carrier's)
    for g in range(G):
        if moved[g] == object_joint:
            moved[g] = max(object_parent, 0)
    common = np.zeros(P, np.int64)         # the pair's deepest shared joint: what moves both moves neither apart
    if windows[0] > 1:                     # (windows of one sample move nothing: no travel, no common joints)
        for e in range(P):
            if pairs[2, e] < 0:
                common[e] = _common(moved[pairs[0, e]], moved[pairs[1, e]], parent)
    evaluation = 0
    for w in windows:
        for a in range(0, M, w):
            if free[a]:                    # within a larger window already proved (the sizes divide each other)
                continue
            b = min(a + w, M) - 1
            mid = (a + b) // 2
            for i in range(n):
                L[i] = max(cum[mid, i] - cum[a, i], cum[b, i] - cum[mid, i])
            _pose(q[mid], T_object[min(mid, T_object.shape[0] - 1)], object_joint, object_parent, T_parent_object,
                  model, work)
            for e in range(P):
                margin[e] = clearance[1, e]
                if b == a:
                    continue
                g = pairs[0, e]
                margin[e] += _travel(g, moved[g], common[e], parent, q_index, kind, work[1], work[5], work[6], work[7],
                                     br, reach, L)
                if pairs[2, e] < 0:
                    g = pairs[1, e]
                    margin[e] += _travel(g, moved[g], common[e], parent, q_index, kind, work[1], work[5], work[6],
                                         work[7], br, reach, L)
            if _free_at(evaluation, model, work, pairs, clearance[0], margin):
                free[a:b + 1] = True
            evaluation += 1
    return free

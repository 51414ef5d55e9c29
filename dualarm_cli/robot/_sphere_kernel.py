"""The compiled loops of the sphere screen (:mod:`dualarm_cli.robot.screen`), numba, in the IK kernel's style.

:func:`joint_poses` is the forward kinematics of the robot's joint tree (revolute and prismatic
joints about any axis), as pinocchio's ``forwardKinematics``; :func:`screen` judges ``N``
configurations: for each, every cluster of pairs must be proved at least its margin apart, coarse to
fine: the two groups' spheres (a group: the geometries of one joint), then each pair's bounding
spheres, then sphere by sphere (or sphere by distance field for a fixture); the first pair not
proved makes the configuration "maybe" (False) and ends its loop.

Speed: the per-configuration code is one function body (the helpers are inlined by numba, each
taking at most 30 arguments, past which Python passes a tuple numba cannot inline) working on arrays
unpacked once per call: a numba call or a tuple unpacked per configuration costs a reference count
per array (about 20 ns each, most of the old kernel's time). Spheres, bounds and groups are kept
struct-of-arrays (rows x, y, z, r), so the innermost loop, one sphere against all spheres of the
other geometry, is a branch-free minimum that LLVM vectorises. No allocation per configuration.
"""

from __future__ import annotations

import numba
import numpy as np

from .distance_field import FIELD_ROW, FIELD_UNIT
from .kinematics import PRISMATIC, REVOLUTE


@numba.njit(cache=True, inline="always")
def _sincos(v):
    """``sin(v), cos(v)`` to about 1e-14 (joint angles, |v| of a few radians): ``v`` less the nearest multiple ``n``
    of pi/2 (two-part pi/2: exact products for small ``n``), the Taylor series to the 13th and 14th power on the
    remainder (|r| <= pi/4: the next terms under 2e-14), the quadrant ``n mod 4`` swapping them without a branch (a
    random angle's quadrant is unpredictable); cheaper than libm's two calls, in the forward kinematics of every
    configuration."""
    n = np.rint(v * 0.6366197723675814)
    r = (v - n * 1.5707963267948966) - n * 6.123233995736766e-17
    x = r * r
    s = r * (1.0 + x * (-1.0 / 6 + x * (1.0 / 120 + x * (-1.0 / 5040 + x * (1.0 / 362880 + x * (-1.0 / 39916800 + x * (
        1.0 / 6227020800)))))))
    c = 1.0 + x * (-0.5 + x * (1.0 / 24 + x * (-1.0 / 720 + x * (1.0 / 40320 + x * (-1.0 / 3628800 + x * (
        1.0 / 479001600 + x * (-1.0 / 87178291200)))))))
    quadrant = np.int64(n) & 3                # sin, cos of quadrants 0..3: (s, c), (c, -s), (-s, -c), (-c, s)
    odd = (quadrant & 1) == 1
    return (c if odd else s) * (1.0 - 2.0 * ((quadrant >> 1) & 1)), \
        (s if odd else c) * (1.0 - 2.0 * (((quadrant + 1) >> 1) & 1))


@numba.njit(cache=True, inline="always")
def joint_poses(q, parent, q_index, kind, axis, R_place, p_place, R, p):
    """World rotations ``R`` (J, 3, 3) and origins ``p`` (J, 3) of joints 1..J-1 (joint 0: the world) at ``q``.

    Joint ``j``: ``T[j] = T[parent[j]] @ (R_place[j], p_place[j]) @ motion``, the motion a rotation by
    ``q[q_index[j]]`` about the unit ``axis[j]`` (``kind`` REVOLUTE) or a translation along it (PRISMATIC). No
    allocation: the local rotation ``L = R_place @ motion`` is built in place in ``R[j]`` (a rotation about z, the
    common case, costs two columns of ``R_place``), then turned into ``R[parent] @ L``.
    """
    for a in range(3):
        p[0, a] = 0.0
        for b in range(3):
            R[0, a, b] = 1.0 if a == b else 0.0
    for j in range(1, parent.shape[0]):
        i = parent[j]
        x, y, z = axis[j, 0], axis[j, 1], axis[j, 2]
        v = q[q_index[j]]
        t0, t1, t2 = p_place[j, 0], p_place[j, 1], p_place[j, 2]
        if kind[j] == REVOLUTE:
            s, c = _sincos(v)
            if x == 0.0 and y == 0.0 and z == 1.0:
                for a in range(3):
                    P0, P1 = R_place[j, a, 0], R_place[j, a, 1]
                    R[j, a, 0], R[j, a, 1], R[j, a, 2] = P0 * c + P1 * s, P1 * c - P0 * s, R_place[j, a, 2]
            else:
                u = 1.0 - c
                M00, M01, M02 = c + u * x * x, u * x * y - s * z, u * x * z + s * y
                M10, M11, M12 = u * x * y + s * z, c + u * y * y, u * y * z - s * x
                M20, M21, M22 = u * x * z - s * y, u * y * z + s * x, c + u * z * z
                for a in range(3):
                    P0, P1, P2 = R_place[j, a, 0], R_place[j, a, 1], R_place[j, a, 2]
                    R[j, a, 0] = P0 * M00 + P1 * M10 + P2 * M20
                    R[j, a, 1] = P0 * M01 + P1 * M11 + P2 * M21
                    R[j, a, 2] = P0 * M02 + P1 * M12 + P2 * M22
        else:
            for a in range(3):
                for b in range(3):
                    R[j, a, b] = R_place[j, a, b]
            if kind[j] == PRISMATIC:
                t0 += v * (R[j, 0, 0] * x + R[j, 0, 1] * y + R[j, 0, 2] * z)
                t1 += v * (R[j, 1, 0] * x + R[j, 1, 1] * y + R[j, 1, 2] * z)
                t2 += v * (R[j, 2, 0] * x + R[j, 2, 1] * y + R[j, 2, 2] * z)
        for a in range(3):
            p[j, a] = p[i, a] + R[i, a, 0] * t0 + R[i, a, 1] * t1 + R[i, a, 2] * t2
        for b in range(3):
            L0, L1, L2 = R[j, 0, b], R[j, 1, b], R[j, 2, b]
            for a in range(3):
                R[j, a, b] = R[i, a, 0] * L0 + R[i, a, 1] * L1 + R[i, a, 2] * L2


@numba.njit(cache=True, inline="always")
def _transform(j, R, p, c, i, w, out):
    """World point of column ``i`` of ``c`` (rows x, y, z in joint ``j``'s frame) into column ``w`` of ``out``."""
    x, y, z = c[0, i], c[1, i], c[2, i]
    out[0, w] = p[j, 0] + R[j, 0, 0] * x + R[j, 0, 1] * y + R[j, 0, 2] * z
    out[1, w] = p[j, 1] + R[j, 1, 0] * x + R[j, 1, 1] * y + R[j, 1, 2] * z
    out[2, w] = p[j, 2] + R[j, 2, 0] * x + R[j, 2, 1] * y + R[j, 2, 2] * z


@numba.njit(cache=True, inline="always")
def _box_distance2(f, x, y, z, fd):
    """The squared distance from world point (x, y, z) to field ``f``'s bounding box (``fd[f]``: :func:`_field_clear`),
    and the point in the field's frame."""
    u = fd[f, 9] + fd[f, 0] * x + fd[f, 1] * y + fd[f, 2] * z
    v = fd[f, 10] + fd[f, 3] * x + fd[f, 4] * y + fd[f, 5] * z
    w = fd[f, 11] + fd[f, 6] * x + fd[f, 7] * y + fd[f, 8] * z
    bu = max(0.0, max(fd[f, 16] - u, u - fd[f, 19]))
    bv = max(0.0, max(fd[f, 17] - v, v - fd[f, 20]))
    bw = max(0.0, max(fd[f, 18] - w, w - fd[f, 21]))
    return bu * bu + bv * bv + bw * bw, u, v, w


@numba.njit(cache=True, inline="always")
def _field_clear(f, x, y, z, need, fd, fi, values):
    """True when world point (x, y, z) is at least ``need`` from field ``f``'s geometry (distance_field.py; ``fd[f]``
    its :data:`FIELD_ROW` floats, ``fi[f]`` its grid's shape and offset into ``values``): the distance to its bounding
    box first (no memory touched), then, if its largest value (``fd[f, 22]``) could, the grid's bound at the nearest
    node (a memory access that often misses the caches)."""
    d2, u, v, w = _box_distance2(f, x, y, z, fd)
    if d2 >= need * need:
        return True
    if need > fd[f, 22]:
        return False
    h = fd[f, 15]
    i = min(max(np.rint((u - fd[f, 12]) / h), 0.0), fi[f, 0] - 1.0)
    j = min(max(np.rint((v - fd[f, 13]) / h), 0.0), fi[f, 1] - 1.0)
    k = min(max(np.rint((w - fd[f, 14]) / h), 0.0), fi[f, 2] - 1.0)
    du, dv, dw = u - (fd[f, 12] + h * i), v - (fd[f, 13] + h * j), w - (fd[f, 14] + h * k)
    n = fi[f, 3] + (np.int64(i) * fi[f, 1] + np.int64(j)) * fi[f, 2] + np.int64(k)
    return values[n] * FIELD_UNIT - np.sqrt(du * du + dv * dv + dw * dw) >= need


@numba.njit(cache=True, inline="always")
def _spheres_apart(a, b, m, start, sph, ws, bnd, wb):
    """True when every sphere of geometry ``a`` is more than ``m`` from every sphere of ``b`` (world centres ``ws``,
    radii ``sph[3]``; ``b``'s world bound ``wb``, radius ``bnd[3, b]``)."""
    for i in range(start[a], start[a + 1]):
        x, y, z, ri = ws[0, i], ws[1, i], ws[2, i], sph[3, i] + m
        dx, dy, dz = x - wb[0, b], y - wb[1, b], z - wb[2, b]
        reach = ri + bnd[3, b]
        if dx * dx + dy * dy + dz * dz >= reach * reach:
            continue                              # this sphere clears the whole of b
        worst = np.inf
        for k in range(start[b], start[b + 1]):
            ex, ey, ez = x - ws[0, k], y - ws[1, k], z - ws[2, k]
            s = ri + sph[3, k]
            worst = min(worst, ex * ex + ey * ey + ez * ez - s * s)
        if worst < 0.0:
            return False
    return True


@numba.njit(cache=True, inline="always")
def _placed(g, k, joint, R, p, start, sph, ws, bnd, wb, placed, bounded, spheres):
    """Geometry ``g``'s world bound (and, with ``spheres``, its spheres) at evaluation ``k``, computed once per
    evaluation (``bounded``, ``placed``: the evaluation that last placed each)."""
    if bounded[g] != k:
        _transform(joint[g], R, p, bnd, g, g, wb)
        bounded[g] = k
    if spheres and placed[g] != k:
        for i in range(start[g], start[g + 1]):
            _transform(joint[g], R, p, sph, i, i, ws)
        placed[g] = k


@numba.njit(cache=True, inline="always")
def _pair_free(k, e, m, joint, R, p, start, sph, ws, bnd, wb, fitted, placed, bounded, pairs, fd, fi, values):
    """True when pair ``e`` is proved at least ``m`` apart at the joint poses ``R, p`` of evaluation ``k``: the
    geometries' bounding spheres, then sphere by sphere (or sphere by field)."""
    a, b, f = pairs[0, e], pairs[1, e], pairs[2, e]
    if not fitted[a] or (f < 0 and not fitted[b]):
        return False
    _placed(a, k, joint, R, p, start, sph, ws, bnd, wb, placed, bounded, False)
    if f >= 0:
        if _field_clear(f, wb[0, a], wb[1, a], wb[2, a], bnd[3, a] + m, fd, fi, values):
            return True
        _placed(a, k, joint, R, p, start, sph, ws, bnd, wb, placed, bounded, True)
        for i in range(start[a], start[a + 1]):
            if not _field_clear(f, ws[0, i], ws[1, i], ws[2, i], sph[3, i] + m, fd, fi, values):
                return False
        return True
    _placed(b, k, joint, R, p, start, sph, ws, bnd, wb, placed, bounded, False)
    dx, dy, dz = wb[0, a] - wb[0, b], wb[1, a] - wb[1, b], wb[2, a] - wb[2, b]
    reach = bnd[3, a] + bnd[3, b] + m
    if dx * dx + dy * dy + dz * dz >= reach * reach:
        return True
    _placed(a, k, joint, R, p, start, sph, ws, bnd, wb, placed, bounded, True)
    _placed(b, k, joint, R, p, start, sph, ws, bnd, wb, placed, bounded, True)
    return _spheres_apart(a, b, m, start, sph, ws, bnd, wb)


@numba.njit(cache=True, inline="always")
def _cluster_margins(clusters, floor, margin, grp, out, reach):
    """``out[c]``: the largest margin of cluster ``c``'s pairs that their floors do not settle (-inf: none left);
    ``reach[c]``: how far apart its two groups' centres (or its group's centre and its field's box) must be to settle
    it (the radii plus ``out[c]``; 0 when nothing is left to settle)."""
    e = 0
    for c in range(clusters.shape[1]):
        out[c] = -np.inf
        while e < clusters[3, c]:
            if floor[e] < margin[e]:
                out[c] = max(out[c], margin[e])
            e += 1
        A, B = clusters[0, c], clusters[1, c]
        reach[c] = 0.0 if out[c] == -np.inf else grp[3, A] + out[c] + (grp[3, B] if clusters[2, c] < 0 else 0.0)


@numba.njit(cache=True, inline="always")
def _free_at(k, joint, R, p, start, sph, ws, bnd, wb, fitted, placed, bounded, pairs, clusters, floor, margin,
             cmargin, reach, gap, grp, wg, fd, fi, values):
    """True when every cluster's pairs are proved apart by their margins at the joint poses ``R, p`` (evaluation
    ``k``, group centres ``wg``): first every cluster's two groups (or group and the world box around its field's box,
    no transform) at once (``reach``,
    :func:`_cluster_margins`: a loop without data-dependent branches into ``gap``), then, for each cluster that fails,
    its group against its field's grid (at ``cmargin``) and its pairs (a pair whose distance ``floor`` bounds at every configuration by at least its margin needs no test)."""
    for c in range(clusters.shape[1]):
        A, B, f = clusters[0, c], clusters[1, c], clusters[2, c]
        if f >= 0:                                # (the clusters of fields come last: a branch predicted right)
            bu = max(0.0, max(fd[f, 23] - wg[0, A], wg[0, A] - fd[f, 26]))      # the world box around the field's box
            bv = max(0.0, max(fd[f, 24] - wg[1, A], wg[1, A] - fd[f, 27]))
            bw = max(0.0, max(fd[f, 25] - wg[2, A], wg[2, A] - fd[f, 28]))
            d2 = bu * bu + bv * bv + bw * bw
        else:
            dx, dy, dz = wg[0, A] - wg[0, B], wg[1, A] - wg[1, B], wg[2, A] - wg[2, B]
            d2 = dx * dx + dy * dy + dz * dz
        gap[c] = d2 - reach[c] * reach[c]
    for c in range(clusters.shape[1]):
        if gap[c] >= 0.0:
            continue
        A, f = clusters[0, c], clusters[2, c]
        if f >= 0 and _field_clear(f, wg[0, A], wg[1, A], wg[2, A], grp[3, A] + cmargin[c], fd, fi, values):
            continue
        for e in range(clusters[3, c - 1] if c else 0, clusters[3, c]):
            if floor[e] < margin[e] and not _pair_free(k, e, margin[e], joint, R, p, start, sph, ws, bnd, wb, fitted,
                                                       placed, bounded, pairs, fd, fi, values):
                return False
    return True


@numba.njit(cache=True, inline="always")
def _pose(qk, Tk, object_joint, object_parent, T_parent_object, tree, R, p, group_joint, grp, wg):
    """Joint poses and group centres at configuration ``qk``; the object's joint at ``Tk`` or, with ``object_parent``
    >= 0, at that joint's pose times ``T_parent_object`` (4, 4) (a carried object)."""
    parent, q_index, kind, axis, R_place, p_place = tree
    joint_poses(qk, parent, q_index, kind, axis, R_place, p_place, R, p)
    if object_joint >= 0:
        o = object_parent
        for a in range(3):
            for b in range(3):
                R[object_joint, a, b] = Tk[a, b] if o < 0 else R[o, a, 0] * T_parent_object[0, b] + \
                    R[o, a, 1] * T_parent_object[1, b] + R[o, a, 2] * T_parent_object[2, b]
            p[object_joint, a] = Tk[a, 3] if o < 0 else p[o, a] + R[o, a, 0] * T_parent_object[0, 3] + \
                R[o, a, 1] * T_parent_object[1, 3] + R[o, a, 2] * T_parent_object[2, 3]
    for h in range(group_joint.shape[0]):
        _transform(group_joint[h], R, p, grp, h, h, wg)


@numba.njit(cache=True)
def unpack(ints, floats):
    """The model's arrays from the packed ``ints`` and ``floats`` (the layout :func:`screen` documents): the joint tree
    ``(parent, q_index, kind, axis, R_place, p_place)``, then ``joint, start, fitted, sph, bnd, fd, fi, group_joint,
    grp`` (``sph`` (4, S), ``bnd`` (4, G), ``grp`` (4, H): rows x, y, z, r)."""
    J, G, F, H = ints[0], ints[1], ints[2], ints[3]
    parent, q_index, kind = ints[4:4 + J], ints[4 + J:4 + 2 * J], ints[4 + 2 * J:4 + 3 * J]
    o = 4 + 3 * J
    joint, start, fitted = ints[o:o + G], ints[o + G:o + 2 * G + 1], ints[o + 2 * G + 1:o + 3 * G + 1]
    o += 3 * G + 1
    fi, group_joint = ints[o:o + 4 * F].reshape((F, 4)), ints[o + 4 * F:o + 4 * F + H]
    S = start[G]
    axis, R_place, p_place = floats[:3 * J].reshape((J, 3)), floats[3 * J:12 * J].reshape((J, 3, 3)), \
        floats[12 * J:15 * J].reshape((J, 3))
    o = 15 * J
    sph, bnd = floats[o:o + 4 * S].reshape((4, S)), floats[o + 4 * S:o + 4 * S + 4 * G].reshape((4, G))
    o += 4 * S + 4 * G
    fd, grp = floats[o:o + FIELD_ROW * F].reshape((F, FIELD_ROW)), floats[o + FIELD_ROW * F:o + FIELD_ROW * F + 4 * H] \
        .reshape((4, H))
    return (parent, q_index, kind, axis, R_place, p_place), joint, start, fitted, sph, bnd, fd, fi, group_joint, grp


@numba.njit(cache=True)
def screen(q, T_object, object_joint, ints, floats, values, pairs, clearance, clusters):
    """``(N,)`` bool: configuration ``k`` of ``q`` (N, nq) is proved free with clearance ``clearance[1, e]`` on every
    pair ``e``: geometries ``pairs[0, e]``, ``pairs[1, e]``, or ``pairs[0, e]`` and field ``pairs[2, e] >= 0``;
    ``clearance[0, e]`` a lower bound on the pair's distance everywhere (-inf if none).

    The pairs come in clusters (:meth:`dualarm_cli.robot.screen.SphereScreen._clustered`): cluster ``c`` holds the
    pairs ``clusters[3, c - 1] <= e < clusters[3, c]`` between group ``clusters[0, c]`` and group ``clusters[1, c]``
    or field ``clusters[2, c] >= 0``; a group is the geometries of one joint, with one sphere containing theirs (its
    test settles all the cluster's pairs at once). The model comes packed (:func:`dualarm_cli.robot.screen.pack_model`:
    few arguments, so a call costs little): ``ints`` = J, G, F, H, then parent, q_index, kind (J each), joint (G),
    start (G + 1), fitted (G), each field's grid shape (3) and offset into ``values`` (F rows), group_joint (H);
    ``floats`` = axis (3J), R_place (9J), p_place (3J), the spheres' x, y, z, r (S each), the bounds' x, y, z, r (G
    each), each field's :data:`FIELD_ROW` floats (F rows), the groups' x, y, z, r (H each).
    Joint ``object_joint`` (when >= 0) is placed at ``T_object[k]`` (or ``T_object[0]`` for all, shape (1, 4, 4)).
    """
    model = unpack(ints, floats)
    work = workspace(model[0][0].shape[0], object_joint, model[4], model[5], model[9])
    cmargin, reach, gap = np.empty(clusters.shape[1]), np.empty(clusters.shape[1]), np.empty(clusters.shape[1])
    _cluster_margins(clusters, clearance[0], clearance[1], model[9], cmargin, reach)
    free = np.zeros(q.shape[0], np.bool_)
    _judge(q, T_object, object_joint, model, values, work, pairs, clearance[0], clearance[1], clusters,
           (cmargin, reach, gap), free)
    return free


@numba.njit(cache=True, _nrt=False)
def _judge(q, T_object, object_joint, model, values, work, pairs, floor, margin, clusters, per_cluster, free):
    """:func:`screen`'s loop over the configurations into ``free``, compiled without numba's reference counting (which
    costs more than the tests: an atomic count per array at every inlined helper; this loop allocates nothing)."""
    tree, joint, start, fitted, sph, bnd, fd, fi, group_joint, grp = model
    R, p, ws, wb, wg, placed, bounded = work
    cmargin, reach, gap = per_cluster
    T_none = T_object[0]
    for k in range(q.shape[0]):
        _pose(q[k], T_object[min(k, T_object.shape[0] - 1)], object_joint, -1, T_none, tree, R, p, group_joint, grp, wg)
        free[k] = _free_at(k, joint, R, p, start, sph, ws, bnd, wb, fitted, placed, bounded, pairs, clusters, floor,
                           margin, cmargin, reach, gap, grp, wg, fd, fi, values)


@numba.njit(cache=True)
def workspace(n_joints, object_joint, sph, bnd, grp):
    """Scratch arrays of one call: joint rotations ``R`` (J, 3, 3) and origins ``p`` (J, 3) (the object's joint last),
    world centres of the spheres ``ws`` (3, S), bounds ``wb`` (3, G) and groups ``wg`` (3, H), ``placed`` and
    ``bounded`` (G,) (the evaluation that placed each geometry's spheres and bound)."""
    J = n_joints + (1 if object_joint >= 0 else 0)
    G = bnd.shape[1]
    return (np.empty((J, 3, 3)), np.empty((J, 3)), np.empty((3, sph.shape[1])), np.empty((3, G)),
            np.empty((3, grp.shape[1])), np.full(G, -1), np.full(G, -1))

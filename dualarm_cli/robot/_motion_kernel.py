"""The sphere screen's windows over a motion's samples (:func:`screen_motion`, docs/collision.md), numba: the
screen's test of :mod:`._sphere_kernel` at a window's middle sample with every pair's clearance grown by how far
its geometries can move within the window."""

from __future__ import annotations

import numba
import numpy as np

from ._sphere_kernel import _cluster_margins, _free_at, _pose, _transform, unpack, workspace
from .kinematics import PRISMATIC


@numba.njit(cache=True, inline="always")
def _travel(g, j, stop, parent, q_index, kind, p, wb, bnd, reach, L):
    """A bound on how far any point of geometry ``g`` (moved by joint ``j`` and its ancestors) moves, relative to joint
    ``stop`` (an ancestor of ``j``, or 0: the world), from where it is at the joint origins ``p`` while each coordinate
    ``i`` moves at most ``L[i]`` along a polyline: ``sum_j L_j (|x - o_j| + sum_{i after j} L_i reach_i)`` over the
    revolute joints ``j`` from ``j`` up to ``stop`` (``|x - o_j|`` bounded by the bounding sphere ``wb[:, g]``,
    ``bnd[3, g]``, the second term by how far the joints after ``j`` can move it from ``o_j`` meanwhile) plus ``L_j``
    of a prismatic one."""
    total = 0.0
    after = 0.0                    # sum over the joints after this one of L_i reach_i
    while j > 0 and j != stop:
        lj = L[q_index[j]]
        if kind[j] == PRISMATIC:
            total += lj
        elif lj > 0.0:
            dx, dy, dz = wb[0, g] - p[j, 0], wb[1, g] - p[j, 1], wb[2, g] - p[j, 2]
            total += lj * (np.sqrt(dx * dx + dy * dy + dz * dz) + bnd[3, g] + after)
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
def _setup(q, joint, object_joint, object_parent, parent, pairs, windows):
    """``cum`` (M, n): each coordinate's path length from the first sample; ``moved`` (G,): the joint that moves each
    geometry (a carried object: its carrier's); ``common`` (P,): each pair's deepest shared joint (what moves both
    moves neither apart; only with windows of more than one sample, which move anything)."""
    M, n, P = q.shape[0], q.shape[1], pairs.shape[1]
    cum = np.zeros((M, n))
    for k in range(1, M):
        for i in range(n):
            cum[k, i] = cum[k - 1, i] + abs(q[k, i] - q[k - 1, i])
    moved = joint.copy()
    for g in range(joint.shape[0]):
        if moved[g] == object_joint:
            moved[g] = max(object_parent, 0)
    common = np.zeros(P, np.int64)
    if windows[0] > 1:
        for e in range(P):
            if pairs[2, e] < 0:
                common[e] = _common(moved[pairs[0, e]], moved[pairs[1, e]], parent)
    return cum, moved, common


@numba.njit(cache=True)
def screen_motion(q, T_object, object_joint, object_parent, T_parent_object, ints, floats, values, pairs, clearance,
                  clusters, reach, windows):
    """``(M,)`` bool: the samples of the polyline ``q`` (M, nq) (consecutive rows joined by straight joint lines) proved
    free as :func:`._sphere_kernel.screen` proves a configuration, a window of them at a time: each window of
    ``windows[0]`` samples (then, where that fails, of each smaller size of ``windows``, the last 1) is judged at its
    middle sample with each geometry's clearance grown by how far it can move within the window (:func:`_travel`,
    with ``reach`` (nq,) the checker's); proved, the whole stretch of the polyline between the window's ends keeps the
    clearance, so its samples are free. A window of one sample is the screen's test. The object is carried by joint
    ``object_parent`` at ``T_parent_object`` (4, 4), or (``object_parent`` -1) at ``T_object`` as in the screen."""
    model = unpack(ints, floats)
    tree, joint = model[0], model[1]
    work = workspace(tree[0].shape[0], object_joint, model[4], model[5], model[9])
    cum, moved, common = _setup(q, joint, object_joint, object_parent, tree[0], pairs, windows)
    free = np.zeros(q.shape[0], np.bool_)
    C = clusters.shape[1]
    scratch = (np.zeros(q.shape[1]), np.empty(pairs.shape[1]), np.empty(C), np.empty(C), np.empty(C),
               np.empty(joint.shape[0]))
    _windows(q, T_object, object_joint, object_parent, T_parent_object, model, values, work, pairs, clearance,
             clusters, reach, windows, cum, moved, common, scratch, free)
    return free


@numba.njit(cache=True, _nrt=False)
def _windows(q, T_object, object_joint, object_parent, T_parent_object, model, values, work, pairs, clearance,
             clusters, reach, windows, cum, moved, common, scratch, free):
    """:func:`screen_motion`'s loop over the windows into ``free``, without reference counting (as
    :func:`._sphere_kernel._judge`); ``scratch``: ``L`` (n,), the pairs' and the clusters' margins, the clusters'
    reaches and gaps (:func:`._sphere_kernel._free_at`), each geometry's travel relative to the world."""
    tree, joint, start, fitted, sph, bnd, fd, fi, group_joint, grp = model
    parent, q_index, kind = tree[0], tree[1], tree[2]
    R, p, ws, wb, wg, placed, bounded = work
    L, margin, cmargin, creach, gap, world = scratch      # (creach: the clusters', not the joints' ``reach``)
    M, n, P = q.shape[0], q.shape[1], pairs.shape[1]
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
                  tree, R, p, group_joint, grp, wg)
            for g in range(joint.shape[0]):        # every bound (the travels measure from them), each geometry's
                _transform(joint[g], R, p, bnd, g, g, wb)          # travel in the world (most pairs share no joint)
                bounded[g] = evaluation
                world[g] = _travel(g, moved[g], 0, parent, q_index, kind, p, wb, bnd, reach, L) if b > a else 0.0
            for e in range(P):
                margin[e] = clearance[1, e]
                if b > a:
                    g, h, c = pairs[0, e], pairs[1, e], common[e]
                    margin[e] += world[g] if c == 0 else _travel(g, moved[g], c, parent, q_index, kind, p, wb, bnd,
                                                                 reach, L)
                    if pairs[2, e] < 0:
                        margin[e] += world[h] if c == 0 else _travel(h, moved[h], c, parent, q_index, kind, p, wb,
                                                                     bnd, reach, L)
            _cluster_margins(clusters, clearance[0], margin, grp, cmargin, creach)
            if _free_at(evaluation, joint, R, p, start, sph, ws, bnd, wb, fitted, placed, bounded, pairs, clusters,
                        clearance[0], margin, cmargin, creach, gap, grp, wg, fd, fi, values):
                for i in range(a, b + 1):
                    free[i] = True
            evaluation += 1

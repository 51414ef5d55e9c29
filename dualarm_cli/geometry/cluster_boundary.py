"""Boundary loops of the planar clusters of a mesh."""

from __future__ import annotations

import numpy as np


def boundary_loops(vertices: np.ndarray, faces: np.ndarray, face_cluster: np.ndarray,
                   cluster_normal: np.ndarray, cluster_offset: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ordered boundary loops of every cluster, projected onto its plane.

    A cluster's boundary is made of the face edges (in winding order) that no other face
    of the same cluster shares; chained head to tail they close into loops. With outward
    winding an outer loop runs counter-clockwise seen from outside and a hole clockwise.
    Where a cluster touches itself at a vertex, incoming and outgoing edges there pair up
    in index order. A mesh with inconsistent winding can leave open chains; they are
    returned as loops too.

    Returns ``points (P, 3)`` m, ``loop_start (L + 1,)`` and ``loop_cluster (L,)`` as in
    :class:`~dualarm_cli.geometry.clusters.Clusters`; loops sorted by cluster, then by
    signed area (outer loops, largest first, then holes).
    """
    n_vertices = len(vertices)
    tail, head = faces.ravel(), np.roll(faces, -1, axis=1).ravel()
    cluster = np.repeat(face_cluster, 3)
    low, high = np.minimum(tail, head), np.maximum(tail, head)
    order = np.lexsort((high, low, cluster))
    key = np.stack([cluster[order], low[order], high[order]], axis=1)
    new_group = np.concatenate([[True], np.any(key[1:] != key[:-1], axis=1)])
    group = np.cumsum(new_group) - 1
    alone = np.bincount(group)[group] == 1
    edges = np.sort(order[alone])                       # boundary half-edges, in face order
    tail, head, cluster = tail[edges], head[edges], cluster[edges]

    successor = _successors(cluster * n_vertices + tail, cluster * n_vertices + head)
    loops = _walk(successor)
    loop_edges = np.concatenate(loops) if loops else np.zeros(0, dtype=np.int64)
    lengths = np.array([len(l) for l in loops], dtype=np.int64)
    loop_cluster = cluster[loop_edges[np.cumsum(lengths) - lengths]] if loops else np.zeros(0, np.int64)

    n = cluster_normal[cluster[loop_edges]]
    points = vertices[tail[loop_edges]]
    points = points - (np.einsum("ij,ij->i", n, points) - cluster_offset[cluster[loop_edges]])[:, None] * n
    start = np.concatenate([[0], np.cumsum(lengths)])
    signed_area = _signed_areas(points, start, cluster_normal[loop_cluster])

    sort = np.lexsort((-signed_area, loop_cluster))
    new_start = np.concatenate([[0], np.cumsum(lengths[sort])]).astype(np.int64)
    take = np.arange(len(points)) + np.repeat(start[sort] - new_start[:-1], lengths[sort])
    return points[take], new_start, loop_cluster[sort].astype(np.int64)


def _successors(tail_key: np.ndarray, head_key: np.ndarray) -> np.ndarray:
    """For each half-edge, the index of a half-edge starting where it ends (-1 if none).

    The k-th edge (in index order) into a (cluster, vertex) pairs with the k-th edge out of it.
    """
    out_order = np.lexsort((np.arange(len(tail_key)), tail_key))
    in_order = np.lexsort((np.arange(len(head_key)), head_key))
    out_sorted = tail_key[out_order]
    in_sorted = head_key[in_order]
    first_out = np.searchsorted(out_sorted, in_sorted, side="left")
    first_in = np.searchsorted(in_sorted, in_sorted, side="left")
    pos = first_out + (np.arange(len(in_sorted)) - first_in)
    valid = pos < len(out_sorted)
    valid[valid] &= out_sorted[pos[valid]] == in_sorted[valid]
    successor = np.full(len(tail_key), -1, dtype=np.int64)
    successor[in_order[valid]] = out_order[pos[valid]]
    return successor


def _walk(successor: np.ndarray) -> list[np.ndarray]:
    """Chains of half-edges following ``successor``: open chains from their first edge, then cycles."""
    has_pred = np.zeros(len(successor), dtype=bool)
    has_pred[successor[successor >= 0]] = True
    starts = np.concatenate([np.flatnonzero(~has_pred), np.arange(len(successor))]).tolist()
    nxt = successor.tolist()
    seen = bytearray(len(successor))
    loops = []
    for e in starts:
        if seen[e]:
            continue
        loop = []
        while e >= 0 and not seen[e]:
            seen[e] = 1
            loop.append(e)
            e = nxt[e]
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def _signed_areas(points: np.ndarray, start: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """``(L,)`` m^2: area of each closed loop, positive when counter-clockwise about ``normal (L, 3)``."""
    if len(start) < 2:
        return np.zeros(0)
    index = np.arange(len(points))
    loop_of_point = np.repeat(np.arange(len(start) - 1), np.diff(start))
    following = np.where(index + 1 < start[loop_of_point + 1], index + 1, start[loop_of_point])
    cross = np.cross(points, points[following])
    per_loop = np.add.reduceat(cross, start[:-1], axis=0) if len(points) else np.zeros((0, 3))
    return 0.5 * np.einsum("ij,ij->i", per_loop, normal)

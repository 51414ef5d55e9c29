"""The Convexity and Contacting tags of planar clusters (rules in docs/clustering.md)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..params import ClusterParams

CONVEX, FLAT, CONCAVE = 1, 0, -1


def edge_convexity(vertices: np.ndarray, faces: np.ndarray, normal: np.ndarray,
                   adjacency: np.ndarray, adjacency_edges: np.ndarray) -> np.ndarray:
    """``(E,)`` bool: whether the edge between the faces ``adjacency (E, 2)`` is convex.

    The edge is concave when each face's unshared vertex lies in front of the other
    face's plane (summed heights, so it is symmetric); ``normal (F, 3)`` unit face normals.
    """
    edge_sum = adjacency_edges.sum(axis=1)
    on_edge = vertices[adjacency_edges[:, 0]]
    height = np.zeros(len(adjacency))
    for this, other in ((0, 1), (1, 0)):
        unshared = faces[adjacency[:, other]].sum(axis=1) - edge_sum
        height += np.einsum("ij,ij->i", normal[adjacency[:, this]], vertices[unshared] - on_edge)
    return height <= 0.0


def convexity_tags(face_cluster: np.ndarray, cluster_normal: np.ndarray, adjacency: np.ndarray,
                   edge_length: np.ndarray, edge_convex: np.ndarray, params: ClusterParams) -> np.ndarray:
    """The Convexity tag ``(C,)`` int8 of each cluster from the edges on its border.

    Each pair of neighbouring clusters meets *flat* when their normals are within
    ``params.flat_angle``, else *convex* or *concave* by the length-weighted majority of
    the mesh edges between them. A cluster is concave (-1) when at least
    ``concave_fraction`` of its border length meets concavely, else convex (1) when at
    least ``convex_fraction`` meets convexly, else flat (0). Open mesh edges are not border.
    ``adjacency (E, 2)`` face pairs, ``edge_length (E,)`` m, ``edge_convex (E,)`` bool.
    """
    n_clusters = len(cluster_normal)
    a, b = face_cluster[adjacency[:, 0]], face_cluster[adjacency[:, 1]]
    border = a != b
    a, b, length = a[border], b[border], edge_length[border]
    signed = np.where(edge_convex[border], length, -length)
    low, high = np.minimum(a, b), np.maximum(a, b)
    pairs, pair_of_edge = np.unique(low * n_clusters + high, return_inverse=True)
    pair_low, pair_high = pairs // n_clusters, pairs % n_clusters
    pair_sign = np.bincount(pair_of_edge, weights=signed, minlength=len(pairs))
    pair_cos = np.einsum("ij,ij->i", cluster_normal[pair_low], cluster_normal[pair_high])
    bent = pair_cos < np.cos(params.flat_angle)
    edge_kind = np.where(bent, np.where(pair_sign >= 0, CONVEX, CONCAVE), FLAT)[pair_of_edge]

    def per_cluster(weight: np.ndarray) -> np.ndarray:
        return (np.bincount(a, weights=weight, minlength=n_clusters)
                + np.bincount(b, weights=weight, minlength=n_clusters))

    total = per_cluster(length)
    concave = per_cluster(np.where(edge_kind == CONCAVE, length, 0.0))
    convex = per_cluster(np.where(edge_kind == CONVEX, length, 0.0))
    tag = np.full(n_clusters, FLAT, dtype=np.int8)
    tag[(convex > 0) & (convex >= params.convex_fraction * total)] = CONVEX
    tag[(concave > 0) & (concave >= params.concave_fraction * total)] = CONCAVE
    return tag


def contacting_tags(kind: str, vertices: np.ndarray, corners: np.ndarray, face_cluster: np.ndarray,
                    cluster_normal: np.ndarray, cluster_area: np.ndarray, convexity: np.ndarray,
                    params: ClusterParams) -> np.ndarray:
    """The Contacting tag ``(C,)`` bool.

    Every contacting cluster has at least ``params.min_contact_area``. An object's
    cluster must lie on its convex hull: no hull vertex further than
    ``hull_tolerance`` beyond the cluster's outermost vertex along its normal. An
    environment's cluster (z up) must face up within ``support_cone_angle`` of +z
    (a support), or be a near-vertical wall (normal within ``wall_angle`` of
    horizontal), or face up more steeply than the cone but be concave (a side of a
    hollow, like a V-groove's face, that holds an object together with the opposite side).
    """
    large = cluster_area >= params.min_contact_area
    if kind == "object":
        return large & (_hull_gap(vertices, corners, face_cluster, cluster_normal)
                        <= params.hull_tolerance)
    tilt = np.arccos(np.clip(cluster_normal[:, 2], -1.0, 1.0))     # angle from +z
    support = tilt <= params.support_cone_angle
    wall = np.abs(tilt - np.pi / 2) <= params.wall_angle
    hollow_side = (tilt < np.pi / 2) & (convexity == CONCAVE)
    return large & (support | wall | hollow_side)


def _hull_gap(vertices: np.ndarray, corners: np.ndarray, face_cluster: np.ndarray,
              cluster_normal: np.ndarray, chunk: int = 1 << 22, hull_above: int = 50_000_000) -> np.ndarray:
    """``(C,)`` m: how far the convex hull reaches beyond each cluster along its normal.

    The hull's reach along ``n`` is the vertices' largest ``n . v``; qhull thins the
    vertices first only when clusters times vertices exceeds ``hull_above``.
    """
    points = vertices
    n_clusters = len(cluster_normal)
    if n_clusters * len(vertices) > hull_above:
        try:
            points = np.ascontiguousarray(vertices[ConvexHull(vertices).vertices])
        except (QhullError, ValueError):   # flat point sets: keep every vertex
            pass
    reach = np.empty(n_clusters)
    step = max(1, chunk // len(points))
    for start in range(0, n_clusters, step):
        reach[start:start + step] = (cluster_normal[start:start + step] @ points.T).max(axis=1)
    height = np.einsum("fkj,fj->fk", corners, cluster_normal[face_cluster]).max(axis=1)
    own = np.full(n_clusters, -np.inf)
    np.maximum.at(own, face_cluster, height)
    return reach - own

"""The Convexity and Contacting tags of planar clusters (rules in docs/clustering.md)."""

from __future__ import annotations

import numpy as np

from ..params import ClusterParams

CONVEX, FLAT, CONCAVE = 1, 0, -1


def convexity_tags(vertices: np.ndarray, faces: np.ndarray, face_cluster: np.ndarray,
                   cluster_normal: np.ndarray, cluster_centroid: np.ndarray, adjacency: np.ndarray,
                   adjacency_edges: np.ndarray, params: ClusterParams) -> np.ndarray:
    """The Convexity tag ``(C,)`` int8 of each cluster from the creases on its border.

    Two neighbouring clusters A, B meet *flat* when their normals are within
    ``params.flat_angle``. Otherwise the crease between them is *convex* when
    ``S = sum over shared edges of (n_A x n_B) . e_A`` is positive (``e_A`` the edge as
    A's winding runs it), *concave* when negative; where the shared border runs mostly
    across the crease line rather than along it (``|S| < 0.5 |n_A x n_B| L``, an island
    or a closed loop), by the centroids instead: convex when
    ``(n_A - n_B) . (c_B - c_A) < 0`` (each lies behind the other's plane).
    A cluster is concave (-1) when at least ``concave_fraction`` of its border length is
    concave, else convex (1) when at least ``convex_fraction`` is convex, else flat (0).
    Open mesh edges are not border. ``adjacency (E, 2)`` face pairs sharing the edges
    ``adjacency_edges (E, 2)``; ``cluster_centroid (C, 3)`` m.
    """
    n_clusters = len(cluster_normal)
    a, b = face_cluster[adjacency[:, 0]], face_cluster[adjacency[:, 1]]
    border = a != b
    a, b = a[border], b[border]
    edge = _edge_along_winding(vertices, faces, adjacency[border, 0], adjacency_edges[border])
    length = np.linalg.norm(edge, axis=1)
    low, high = np.minimum(a, b), np.maximum(a, b)
    pairs, pair_of_edge = np.unique(low * n_clusters + high, return_inverse=True)
    n_low, n_high = cluster_normal[pairs // n_clusters], cluster_normal[pairs % n_clusters]
    crease = np.einsum("ij,ij->i", np.cross(cluster_normal[a], cluster_normal[b]), edge)
    pair_crease = np.bincount(pair_of_edge, weights=crease, minlength=len(pairs))
    pair_length = np.bincount(pair_of_edge, weights=length, minlength=len(pairs))
    along = np.abs(pair_crease) >= 0.5 * np.linalg.norm(np.cross(n_low, n_high), axis=1) * pair_length
    behind = np.einsum("ij,ij->i", n_low - n_high, cluster_centroid[pairs % n_clusters]
                       - cluster_centroid[pairs // n_clusters]) < 0
    convex_pair = np.where(along, pair_crease > 0, behind)
    bent = np.einsum("ij,ij->i", n_low, n_high) < np.cos(params.flat_angle)
    edge_kind = np.where(bent, np.where(convex_pair, CONVEX, CONCAVE), FLAT)[pair_of_edge]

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


def _edge_along_winding(vertices: np.ndarray, faces: np.ndarray, face: np.ndarray,
                        edge: np.ndarray) -> np.ndarray:
    """``(E, 3)`` m: each edge ``edge (E, 2)`` (vertex ids) as a vector in the winding of ``face (E,)``."""
    corners = faces[face]
    at_u = np.argmax(corners == edge[:, :1], axis=1)
    forward = corners[np.arange(len(face)), (at_u + 1) % 3] == edge[:, 1]
    tail = np.where(forward, edge[:, 0], edge[:, 1])
    head = np.where(forward, edge[:, 1], edge[:, 0])
    return vertices[head] - vertices[tail]


def contacting_tags(kind: str, vertices: np.ndarray, corners: np.ndarray, face_cluster: np.ndarray,
                    cluster_normal: np.ndarray, cluster_area: np.ndarray, convexity: np.ndarray,
                    params: ClusterParams, support_friction: float,
                    hull_vertices: np.ndarray | None = None) -> np.ndarray:
    """The Contacting tag ``(C,)`` bool.

    ``support_friction`` is the Coulomb coefficient of the part on the environment
    (:attr:`~dualarm_cli.params.ContactParams.friction`): its cone's half-angle is ``atan`` of it.
    ``hull_vertices`` ``(H, 3)``: the object's convex hull's vertices, when the caller has them.

    Every contacting cluster has at least ``params.min_contact_area``. An object's
    cluster must lie on its convex hull: no hull vertex further than
    ``hull_tolerance`` beyond the cluster's outermost vertex along its normal. An
    environment's cluster (z up) must face up within the friction cone about +z
    (a support), or be a near-vertical wall (normal within ``wall_angle`` of
    horizontal), or face up more steeply than the cone but be concave (a side of a
    hollow, like a V-groove's face, that holds an object together with the opposite side).
    """
    large = cluster_area >= params.min_contact_area
    if kind == "object":
        return large & (_hull_gap(vertices, corners, face_cluster, cluster_normal, hull_vertices)
                        <= params.hull_tolerance)
    tilt = np.arccos(np.clip(cluster_normal[:, 2], -1.0, 1.0))     # angle from +z
    support = tilt <= np.arctan(support_friction)
    wall = np.abs(tilt - np.pi / 2) <= params.wall_angle
    hollow_side = (tilt < np.pi / 2) & (convexity == CONCAVE)
    return large & (support | wall | hollow_side)


def _hull_gap(vertices: np.ndarray, corners: np.ndarray, face_cluster: np.ndarray,
              cluster_normal: np.ndarray, hull_vertices: np.ndarray | None, chunk: int = 1 << 22,
              hull_above: int = 50_000_000) -> np.ndarray:
    """``(C,)`` m: how far the convex hull reaches beyond each cluster along its normal.

    The hull's reach along ``n`` is the vertices' largest ``n . v``; the hull's own vertices
    (``hull_vertices`` ``(H, 3)``, or qhull's through :func:`dualarm_cli.part.convex_hull`)
    stand for them only when clusters times vertices exceeds ``hull_above``.
    """
    points = vertices
    n_clusters = len(cluster_normal)
    if n_clusters * len(vertices) > hull_above:
        if hull_vertices is None:
            from ..part import convex_hull  # imported here: a command that does not build pays nothing for it

            hull_vertices = convex_hull(vertices).vertices
        points = np.ascontiguousarray(hull_vertices)
    reach = np.empty(n_clusters)
    step = max(1, chunk // len(points))
    for start in range(0, n_clusters, step):
        reach[start:start + step] = (cluster_normal[start:start + step] @ points.T).max(axis=1)
    height = np.einsum("fkj,fj->fk", corners, cluster_normal[face_cluster]).max(axis=1)
    own = np.full(n_clusters, -np.inf)
    np.maximum.at(own, face_cluster, height)
    return reach - own

"""Planar clustering of a triangle mesh (the offline phase of the placement planner).

Interface shared by the db layer and the placement planner; see ``cluster_mesh``.
The algorithm and every parameter are described in docs/clustering.md.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
import trimesh

from ..errors import InputError
from ..params import ClusterParams
from .cluster_boundary import boundary_loops
from .cluster_tags import contacting_tags, convexity_tags, edge_convexity

Kind = Literal["object", "environment"]


class Clusters(NamedTuple):
    """Planar clusters of a mesh with ``F`` faces, ``C`` clusters and ``L`` boundary loops.

    All coordinates are in the mesh's own frame, metres.

    - ``face_cluster`` ``(F,)`` int64: cluster id of each face.
    - ``normal`` ``(C, 3)``, ``offset`` ``(C,)``: plane ``normal . x = offset``, ``normal``
      a unit vector pointing out of the solid.
    - ``area`` ``(C,)`` m^2, ``centroid`` ``(C, 3)`` (area-weighted, on the faces).
    - ``convexity`` ``(C,)`` int8: 1 convex, 0 flat, -1 concave.
    - ``contacting`` ``(C,)`` bool: the Contacting tag.
    - ``boundary_points`` ``(P, 3)``, ``boundary_loop_start`` ``(L + 1,)`` int64,
      ``boundary_loop_cluster`` ``(L,)`` int64: boundary loop ``l`` of cluster
      ``boundary_loop_cluster[l]`` is ``boundary_points[start[l]:start[l + 1]]``, its
      points in order, projected onto the cluster's plane, counter-clockwise seen from
      outside (along ``-normal``) for an outer loop.
    """

    face_cluster: np.ndarray
    normal: np.ndarray
    offset: np.ndarray
    area: np.ndarray
    centroid: np.ndarray
    convexity: np.ndarray
    contacting: np.ndarray
    boundary_points: np.ndarray
    boundary_loop_start: np.ndarray
    boundary_loop_cluster: np.ndarray

    @property
    def count(self) -> int:
        return int(len(self.area))

    def boundary_loops(self, cluster: int) -> list[np.ndarray]:
        """The boundary loops ``[(B, 3), ...]`` of one cluster."""
        loops = np.flatnonzero(self.boundary_loop_cluster == cluster)
        start = self.boundary_loop_start
        return [self.boundary_points[start[l]:start[l + 1]] for l in loops]


def cluster_mesh(vertices: np.ndarray, faces: np.ndarray, kind: Kind,
                 params: ClusterParams = ClusterParams()) -> Clusters:
    """Planar clusters of the mesh ``vertices (V, 3)`` m, ``faces (F, 3)`` (outward winding).

    ``kind`` selects the Contacting rule: ``"object"`` (clusters on the convex hull) or
    ``"environment"`` (z up: supports, walls and hollow sides). Raises
    :class:`InputError` for arrays of the wrong shape, indices out of range, non-finite
    coordinates or an unknown ``kind``.
    """
    vertices, faces = _checked_mesh(vertices, faces, kind)
    corners = vertices[faces]                                         # (F, 3, 3)
    normal, area = face_normals_areas(corners)
    degenerate = area < params.degenerate_area
    if degenerate.all():
        raise InputError(f"mesh: all {len(faces)} faces have an area below "
                         f"{params.degenerate_area:g} m^2; repair the mesh or check its units")
    adjacency, adjacency_edges = trimesh.graph.face_adjacency(faces=faces, return_edges=True)
    adjacency = np.asarray(adjacency, dtype=np.int64).reshape(-1, 2)
    adjacency_edges = np.asarray(adjacency_edges, dtype=np.int64).reshape(-1, 2)

    face_cluster = grow_clusters(corners, normal, area, degenerate,
                                 neighbour_table(adjacency, len(faces)), params)
    c_normal, c_offset, c_area, c_centroid = cluster_planes(face_cluster, corners, normal, area)

    convex = edge_convexity(vertices, faces, normal, adjacency, adjacency_edges)
    edge_length = np.linalg.norm(vertices[adjacency_edges[:, 0]] - vertices[adjacency_edges[:, 1]], axis=1)
    convexity = convexity_tags(face_cluster, c_normal, adjacency, edge_length, convex, params)
    contacting = contacting_tags(kind, vertices, corners, face_cluster, c_normal, c_area, convexity, params)
    points, loop_start, loop_cluster = boundary_loops(vertices, faces, face_cluster, c_normal, c_offset)
    return Clusters(face_cluster=face_cluster, normal=c_normal, offset=c_offset, area=c_area,
                    centroid=c_centroid, convexity=convexity, contacting=contacting,
                    boundary_points=points, boundary_loop_start=loop_start,
                    boundary_loop_cluster=loop_cluster)


def _checked_mesh(vertices, faces, kind) -> tuple[np.ndarray, np.ndarray]:
    if kind not in ("object", "environment"):
        raise InputError(f"cluster kind {kind!r}: must be 'object' or 'environment'")
    vertices = np.asarray(vertices, dtype=np.float64)
    faces_in = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise InputError(f"mesh vertices: shape {vertices.shape}, expected (V, 3) with V > 0")
    if faces_in.ndim != 2 or faces_in.shape[1] != 3 or len(faces_in) == 0:
        raise InputError(f"mesh faces: shape {faces_in.shape}, expected (F, 3) with F > 0")
    if not np.issubdtype(faces_in.dtype, np.integer):
        raise InputError(f"mesh faces: dtype {faces_in.dtype}, expected integer vertex indices")
    faces = faces_in.astype(np.int64)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(f"mesh faces: vertex indices span [{faces.min()}, {faces.max()}], "
                         f"outside [0, {len(vertices) - 1}]; repair the mesh")
    if not np.all(np.isfinite(vertices)):
        raise InputError("mesh vertices: NaN or infinite coordinates; repair the mesh")
    return vertices, faces


def face_normals_areas(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals ``(F, 3)`` (zero for a degenerate face) and areas ``(F,)`` m^2 of triangles ``(F, 3, 3)``."""
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    norm = np.linalg.norm(cross, axis=1)
    normal = np.divide(cross, norm[:, None], out=np.zeros_like(cross), where=norm[:, None] > 0)
    return normal, 0.5 * norm


def neighbour_table(adjacency: np.ndarray, n_faces: int) -> np.ndarray:
    """``(F, K)`` int64: the faces sharing an edge with each face, padded with -1 (K = largest degree)."""
    both = np.concatenate([adjacency, adjacency[:, ::-1]])
    both = both[np.lexsort((both[:, 1], both[:, 0]))]
    if len(both) == 0:
        return np.full((n_faces, 1), -1, dtype=np.int64)
    counts = np.bincount(both[:, 0], minlength=n_faces)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.arange(len(both)) - first[both[:, 0]]
    table = np.full((n_faces, max(int(counts.max()), 1)), -1, dtype=np.int64)
    table[both[:, 0], rank] = both[:, 1]
    return table


def seed_order(area: np.ndarray, degenerate: np.ndarray, quantum: float) -> np.ndarray:
    """Non-degenerate face indices, largest area first; areas within ``quantum`` (relative) tie by index."""
    step = quantum * float(area.max())
    key = np.floor(area / step) if step > 0 else np.zeros_like(area)
    order = np.lexsort((np.arange(len(area)), -key))
    return order[~degenerate[order]]


def grow_clusters(corners: np.ndarray, normal: np.ndarray, area: np.ndarray, degenerate: np.ndarray,
                  neighbours: np.ndarray, params: ClusterParams) -> np.ndarray:
    """Cluster id ``(F,)`` of each face by region growing (ids in seed order, from 0).

    ``corners (F, 3, 3)``, unit ``normal (F, 3)``, ``area (F,)``, ``degenerate (F,)``
    (faces without a normal), ``neighbours (F, K)`` from :func:`neighbour_table`.
    """
    label = np.full(len(area), -1, dtype=np.int64)
    grower = _Grower(corners, normal, degenerate, normal * area[:, None],
                     corners.mean(axis=1) * area[:, None], area, neighbours, label,
                     np.cos(params.normal_angle), params.plane_distance)
    cluster = 0
    for seed in seed_order(area, degenerate, params.seed_area_quantum).tolist():
        if label[seed] < 0:
            grower.grow(seed, cluster)
            cluster += 1
    return _attach_leftovers(label, neighbours, cluster)


class _Grower:
    """Grows one cluster at a time from a seed, breadth first, with vectorised frontier rounds."""

    def __init__(self, corners, normal, degenerate, weighted_normal, weighted_centre, area, neighbours,
                 label, cos_angle, distance):
        self.corners, self.normal, self.degenerate = corners, normal, degenerate
        self.weighted_normal, self.weighted_centre, self.area = weighted_normal, weighted_centre, area
        self.neighbours, self.label = neighbours, label
        self.cos_angle, self.distance = cos_angle, distance
        self._scratch = np.zeros(len(area), dtype=np.int8)

    def _fits(self, faces: np.ndarray, sum_normal: np.ndarray, sum_centre: np.ndarray,
              sum_area: float) -> np.ndarray:
        """Which ``faces`` pass the angle and plane-distance tests against the running plane."""
        n = sum_normal / np.linalg.norm(sum_normal)
        d = float(n @ sum_centre) / sum_area
        ok = (self.normal[faces] @ n >= self.cos_angle) | self.degenerate[faces]
        return ok & (np.abs(self.corners[faces] @ n - d).max(axis=1) <= self.distance)

    def grow(self, seed: int, cluster: int) -> None:
        """Label the faces of the cluster grown from ``seed``."""
        label = self.label
        label[seed] = cluster
        sum_normal = self.weighted_normal[seed].copy()
        sum_centre = self.weighted_centre[seed].copy()
        sum_area = float(self.area[seed])
        new = np.array([seed])
        parts = [new]
        while True:
            frontier = self.neighbours[new].ravel()
            frontier = frontier[frontier >= 0]
            frontier = np.unique(frontier[label[frontier] < 0])
            if len(frontier) == 0:
                break
            new = frontier[self._fits(frontier, sum_normal, sum_centre, sum_area)]
            if len(new) == 0:
                break
            label[new] = cluster
            parts.append(new)
            sum_normal += self.weighted_normal[new].sum(axis=0)
            sum_centre += self.weighted_centre[new].sum(axis=0)
            sum_area += float(self.area[new].sum())
        if len(parts) > 1:
            self._evict_misfits(np.concatenate(parts), seed, sum_normal, sum_centre, sum_area)

    def _evict_misfits(self, members, seed, sum_normal, sum_centre, sum_area) -> None:
        """Release members that no longer fit the cluster's final plane (it drifts while
        growing), and then any part no longer connected to the seed, until all fit."""
        while True:
            keep = self._fits(members, sum_normal, sum_centre, sum_area) | (members == seed)
            if keep.all():
                return
            keep[keep] = self._connected_to(seed, members[keep])
            out = members[~keep]
            self.label[out] = -1
            members = members[keep]
            sum_normal = sum_normal - self.weighted_normal[out].sum(axis=0)
            sum_centre = sum_centre - self.weighted_centre[out].sum(axis=0)
            sum_area -= float(self.area[out].sum())

    def _connected_to(self, seed: int, members: np.ndarray) -> np.ndarray:
        """``(len(members),)`` bool: which ``members`` the seed reaches through members."""
        mark = self._scratch
        mark[members] = 1                               # 1: member not reached, 2: reached
        mark[seed] = 2
        new = np.array([seed])
        while len(new):
            nb = self.neighbours[new].ravel()
            nb = nb[nb >= 0]
            new = np.unique(nb[mark[nb] == 1])
            mark[new] = 2
        reached = mark[members] == 2
        mark[members] = 0
        return reached


def _attach_leftovers(label: np.ndarray, neighbours: np.ndarray, n_clusters: int) -> np.ndarray:
    """Free degenerate faces (never seeds) take the lowest cluster id among their
    neighbours, without the angle and distance tests, repeatedly; those cut off from every
    cluster get a cluster each."""
    while True:
        free = np.flatnonzero(label < 0)
        if len(free) == 0:
            return label
        nb = neighbours[free]
        nb_label = np.where(nb >= 0, label[np.maximum(nb, 0)], -1)
        nb_label = np.where(nb_label >= 0, nb_label, np.iinfo(np.int64).max)
        best = nb_label.min(axis=1)
        reached = best < np.iinfo(np.int64).max
        if not reached.any():
            label[free] = n_clusters + np.arange(len(free))
            return label
        label[free[reached]] = best[reached]


def cluster_planes(face_cluster: np.ndarray, corners: np.ndarray, normal: np.ndarray,
                   area: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per cluster: unit area-weighted ``normal (C, 3)``, ``offset (C,)`` (the plane through the
    centroid), ``area (C,)`` m^2 and area-weighted ``centroid (C, 3)`` m.

    A cluster of degenerate faces only (no normal, no area) gets the normal +z and the
    mean of its face centres.
    """
    n_clusters = int(face_cluster.max()) + 1
    centre = corners.mean(axis=1)
    c_area = np.bincount(face_cluster, weights=area, minlength=n_clusters)
    sum_normal = _sum_per_cluster(face_cluster, normal * area[:, None], n_clusters)
    sum_centre = _sum_per_cluster(face_cluster, centre * area[:, None], n_clusters)
    mean_centre = (_sum_per_cluster(face_cluster, centre, n_clusters)
                   / np.bincount(face_cluster, minlength=n_clusters)[:, None])
    norm = np.linalg.norm(sum_normal, axis=1)
    c_normal = np.where(norm[:, None] > 0, sum_normal / np.where(norm > 0, norm, 1.0)[:, None],
                        np.array([0.0, 0.0, 1.0]))
    c_centroid = np.where(c_area[:, None] > 0, sum_centre / np.where(c_area > 0, c_area, 1.0)[:, None],
                          mean_centre)
    return c_normal, np.einsum("ij,ij->i", c_normal, c_centroid), c_area, c_centroid


def _sum_per_cluster(face_cluster: np.ndarray, values: np.ndarray, n_clusters: int) -> np.ndarray:
    """``(C, k)``: the sums of the rows of ``values (F, k)`` over each cluster's faces."""
    return np.stack([np.bincount(face_cluster, weights=values[:, k], minlength=n_clusters)
                     for k in range(values.shape[1])], axis=1)

"""Region growing of planar clusters over the face adjacency graph (see docs/clustering.md).

Two phases: clusters grow from seeds within a margin of the bounds, then neighbouring
clusters merge while their union still fits the full bounds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..params import ClusterParams


class FaceGeometry(NamedTuple):
    """What the growing needs per face: ``corners (F, 3, 3)`` m, unit ``normal (F, 3)``
    (zero when degenerate), ``area (F,)`` m^2, ``degenerate (F,)`` bool, and the
    area-weighted ``weighted_normal (F, 3)`` and ``weighted_centre (F, 3)``."""

    corners: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    degenerate: np.ndarray
    weighted_normal: np.ndarray
    weighted_centre: np.ndarray

    @classmethod
    def of(cls, corners: np.ndarray, normal: np.ndarray, area: np.ndarray,
           degenerate_area: float) -> FaceGeometry:
        return cls(corners, normal, area, area < degenerate_area, normal * area[:, None],
                   corners.mean(axis=1) * area[:, None])


class PlaneFit(NamedTuple):
    """A face fits a plane when its normal is within ``acos(cos_angle)`` of the plane's and
    its vertices within ``distance`` m of it."""

    cos_angle: float
    distance: float

    def fits(self, geometry: FaceGeometry, faces: np.ndarray, sum_normal: np.ndarray,
             sum_centre: np.ndarray, sum_area: float) -> np.ndarray:
        """``(len(faces),)`` bool against the plane of area-weighted sums ``sum_normal (3,)``,
        ``sum_centre (3,)``, ``sum_area`` (normal along the sum, through the centroid).
        Degenerate faces pass the angle test."""
        n = sum_normal / np.linalg.norm(sum_normal)
        d = float(n @ sum_centre) / sum_area
        ok = (geometry.normal[faces] @ n >= self.cos_angle) | geometry.degenerate[faces]
        return ok & (np.abs(geometry.corners[faces] @ n - d).max(axis=1) <= self.distance)


def region_clusters(geometry: FaceGeometry, adjacency: np.ndarray, edge_length: np.ndarray,
                    params: ClusterParams) -> np.ndarray:
    """Cluster id ``(F,)`` of each face, ids ``0..C-1`` in seed order.

    ``adjacency (E, 2)`` pairs of faces sharing an edge, ``edge_length (E,)`` m.
    Every face ends up within ``params.normal_angle`` and ``params.plane_distance`` of its
    cluster's plane (degenerate faces: the distance only, or none if cut off), and every
    cluster is edge-connected.
    """
    neighbours = neighbour_table(adjacency, len(geometry.area))
    margin = params.grow_margin
    growing = PlaneFit(np.cos(margin * params.normal_angle), margin * params.plane_distance)
    label = grow_clusters(geometry, neighbours, growing, params.seed_area_quantum)
    full = PlaneFit(np.cos(params.normal_angle), params.plane_distance)
    return merge_clusters(label, geometry, adjacency, edge_length, full)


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


def grow_clusters(geometry: FaceGeometry, neighbours: np.ndarray, bounds: PlaneFit,
                  seed_area_quantum: float) -> np.ndarray:
    """Cluster id ``(F,)`` of each face by region growing from seeds in :func:`seed_order`;
    ``neighbours (F, K)`` from :func:`neighbour_table`."""
    label = np.full(len(geometry.area), -1, dtype=np.int64)
    grower = _Grower(geometry, neighbours, label, bounds)
    cluster = 0
    for seed in seed_order(geometry.area, geometry.degenerate, seed_area_quantum).tolist():
        if label[seed] < 0:
            grower.grow(seed, cluster)
            cluster += 1
    return _attach_leftovers(label, neighbours, cluster)


class _Grower:
    """Grows one cluster at a time from a seed, breadth first, with vectorised frontier rounds."""

    def __init__(self, geometry: FaceGeometry, neighbours: np.ndarray, label: np.ndarray, bounds: PlaneFit):
        self.geometry, self.neighbours, self.label, self.bounds = geometry, neighbours, label, bounds
        self._scratch = np.zeros(len(label), dtype=np.int8)
        self._position = np.zeros(len(label), dtype=np.int64)
        self._count = np.arange(len(label))

    def _distinct(self, faces: np.ndarray) -> np.ndarray:
        """``faces`` without repeats (the last copy of each kept; cheaper than a sort)."""
        position, count = self._position, self._count[:len(faces)]
        position[faces] = count
        return faces[position[faces] == count]

    def grow(self, seed: int, cluster: int) -> None:
        """Label the faces of the cluster grown from ``seed``."""
        g, label = self.geometry, self.label
        label[seed] = cluster
        sum_normal = g.weighted_normal[seed].copy()
        sum_centre = g.weighted_centre[seed].copy()
        sum_area = float(g.area[seed])
        new = np.array([seed])
        parts = [new]
        while True:
            frontier = self.neighbours[new].ravel()
            frontier = frontier[frontier >= 0]
            frontier = self._distinct(frontier[label[frontier] < 0])
            if len(frontier) == 0:
                break
            new = frontier[self.bounds.fits(g, frontier, sum_normal, sum_centre, sum_area)]
            if len(new) == 0:
                break
            label[new] = cluster
            parts.append(new)
            sum_normal += g.weighted_normal[new].sum(axis=0)
            sum_centre += g.weighted_centre[new].sum(axis=0)
            sum_area += float(g.area[new].sum())
        if len(parts) > 1:
            self._evict_misfits(np.concatenate(parts), seed, sum_normal, sum_centre, sum_area)

    def _evict_misfits(self, members, seed, sum_normal, sum_centre, sum_area) -> None:
        """Release members that no longer fit the cluster's final plane (it drifts while
        growing), and then any part no longer connected to the seed, until all fit."""
        g = self.geometry
        while True:
            keep = self.bounds.fits(g, members, sum_normal, sum_centre, sum_area) | (members == seed)
            if keep.all():
                return
            keep[keep] = self._connected_to(seed, members[keep])
            out = members[~keep]
            self.label[out] = -1
            members = members[keep]
            sum_normal = sum_normal - g.weighted_normal[out].sum(axis=0)
            sum_centre = sum_centre - g.weighted_centre[out].sum(axis=0)
            sum_area -= float(g.area[out].sum())

    def _connected_to(self, seed: int, members: np.ndarray) -> np.ndarray:
        """``(len(members),)`` bool: which ``members`` the seed reaches through members."""
        mark = self._scratch
        mark[members] = 1                               # 1: member not reached, 2: reached
        mark[seed] = 2
        new = np.array([seed])
        while len(new):
            nb = self.neighbours[new].ravel()
            nb = nb[nb >= 0]
            new = self._distinct(nb[mark[nb] == 1])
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


def merge_clusters(label: np.ndarray, geometry: FaceGeometry, adjacency: np.ndarray,
                   edge_length: np.ndarray, bounds: PlaneFit) -> np.ndarray:
    """Merge neighbouring clusters while every face of the union fits the union's plane.

    Clusters are visited smallest area first (ties by id); each tries its neighbours in
    order of the border length they share (longest first), skipping those whose normal is
    further than the angle bound from its own, and merges into the first that fits. Passes
    repeat until none merges. Returns the new labels, ids renumbered in their old order.
    """
    n = int(label.max()) + 1
    members = np.split(np.argsort(label, kind="stable"), np.cumsum(np.bincount(label, minlength=n))[:-1])
    sum_normal = sum_per_cluster(label, geometry.weighted_normal, n)
    sum_centre = sum_per_cluster(label, geometry.weighted_centre, n)
    sum_area = np.bincount(label, weights=geometry.area, minlength=n)
    norm = np.linalg.norm(sum_normal, axis=1)
    unit = sum_normal / np.where(norm > 0, norm, np.inf)[:, None]   # zero for degenerate-only clusters
    border = _shared_borders(label, adjacency, edge_length, n)
    owner = np.arange(n)
    alive = [True] * n
    merged = True
    while merged:
        merged = False
        for k in np.lexsort((np.arange(n), sum_area)).tolist():
            if not alive[k]:
                continue
            for j in sorted(border[k], key=lambda j: (-border[k][j], j)):
                if unit[k] @ unit[j] < bounds.cos_angle:
                    continue
                union = np.concatenate([members[j], members[k]])
                s_normal, s_centre = sum_normal[j] + sum_normal[k], sum_centre[j] + sum_centre[k]
                s_area = float(sum_area[j] + sum_area[k])
                if not bounds.fits(geometry, union, s_normal, s_centre, s_area).all():
                    continue
                members[j], sum_normal[j], sum_centre[j], sum_area[j] = union, s_normal, s_centre, s_area
                unit[j] = s_normal / np.linalg.norm(s_normal)
                owner[k], alive[k], merged = j, False, True
                _join_borders(border, k, j)
                break
    while True:                                         # follow chains k -> j -> ... to the survivor
        root = owner[owner]
        if np.array_equal(root, owner):
            break
        owner = root
    new_id = np.cumsum(alive) - 1
    return new_id[owner[label]]


def _shared_borders(label: np.ndarray, adjacency: np.ndarray, edge_length: np.ndarray,
                    n: int) -> list[dict[int, float]]:
    """``border[a][b]``: the length (m) of the edges between clusters a and b."""
    a, b = label[adjacency[:, 0]], label[adjacency[:, 1]]
    between = a != b
    key = np.minimum(a, b)[between] * n + np.maximum(a, b)[between]
    pairs, pair_of_edge = np.unique(key, return_inverse=True)
    length = np.bincount(pair_of_edge, weights=edge_length[between], minlength=len(pairs))
    border: list[dict[int, float]] = [{} for _ in range(n)]
    for pair, l in zip(pairs.tolist(), length.tolist()):
        low, high = divmod(pair, n)
        border[low][high] = border[high][low] = l
    return border


def _join_borders(border: list[dict[int, float]], k: int, j: int) -> None:
    """Cluster k has merged into j: j takes over k's borders."""
    for m, l in border[k].items():
        del border[m][k]
        if m != j:
            border[j][m] = border[m][j] = border[j].get(m, 0.0) + l
    border[k] = {}


def sum_per_cluster(face_cluster: np.ndarray, values: np.ndarray, n_clusters: int) -> np.ndarray:
    """``(C, k)``: the sums of the rows of ``values (F, k)`` over each cluster's faces."""
    return np.stack([np.bincount(face_cluster, weights=values[:, k], minlength=n_clusters)
                     for k in range(values.shape[1])], axis=1)

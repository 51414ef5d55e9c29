"""Planar clustering of a triangle mesh (the offline phase of the placement planner).

Interface shared by the db layer and the placement planner; see ``cluster_mesh``.
The algorithm and every parameter are described in docs/clustering.md.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np

from ..errors import InputError
from ..params import ClusterParams, ContactParams
from .cluster_boundary import boundary_loops
from .cluster_tags import contacting_tags, convexity_tags
from .region_growing import FaceGeometry, region_clusters, sum_per_cluster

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
                 params: ClusterParams = ClusterParams(), support_friction: float = ContactParams.friction,
                 hull_vertices: np.ndarray | None = None) -> Clusters:
    """Planar clusters of the mesh ``vertices (V, 3)`` m, ``faces (F, 3)`` (outward winding).

    ``kind`` selects the Contacting rule: ``"object"`` (clusters on the convex hull) or
    ``"environment"`` (z up: supports within the cone of ``support_friction``, the part's Coulomb
    coefficient on it; walls and hollow sides). ``hull_vertices`` ``(H, 3)``: the convex hull's
    vertices when the caller has them (a :class:`~dualarm_cli.part.Part`'s), for a large object. Raises
    :class:`InputError` for arrays of the wrong shape, indices out of range, non-finite
    coordinates, an unknown ``kind`` or non-positive bounds in ``params``.
    """
    vertices, faces = _checked_mesh(vertices, faces, kind)
    _check_params(params)
    corners = vertices[faces]                                         # (F, 3, 3)
    normal, area = face_normals_areas(corners)
    if np.all(area < params.degenerate_area):
        raise InputError(f"mesh: all {len(faces)} faces have an area below "
                         f"{params.degenerate_area:g} m^2; repair the mesh or check its units")
    import trimesh  # imported here: a command that does not build pays nothing for it (start-up)

    adjacency, adjacency_edges = trimesh.graph.face_adjacency(faces=faces, return_edges=True)
    adjacency = np.asarray(adjacency, dtype=np.int64).reshape(-1, 2)
    adjacency_edges = np.asarray(adjacency_edges, dtype=np.int64).reshape(-1, 2)
    edge_length = np.linalg.norm(vertices[adjacency_edges[:, 0]] - vertices[adjacency_edges[:, 1]], axis=1)

    geometry = FaceGeometry.of(corners, normal, area, params.degenerate_area)
    face_cluster = region_clusters(geometry, adjacency, edge_length, params)
    c_normal, c_offset, c_area, c_centroid = cluster_planes(face_cluster, corners, normal, area)

    convexity = convexity_tags(vertices, faces, face_cluster, c_normal, c_centroid, adjacency,
                               adjacency_edges, params)
    contacting = contacting_tags(kind, vertices, corners, face_cluster, c_normal, c_area, convexity, params,
                                 support_friction, hull_vertices)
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


def _check_params(params: ClusterParams) -> None:
    positive = ("normal_angle", "plane_distance", "flat_angle", "wall_angle")
    bad = [name for name in positive if not getattr(params, name) > 0]
    if not 0 < params.grow_margin <= 1:
        bad.append("grow_margin")
    if bad:
        raise InputError(f"cluster parameters {', '.join(bad)}: must be positive "
                         f"(grow_margin in (0, 1]); got {params}")


def face_normals_areas(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals ``(F, 3)`` (zero for a degenerate face) and areas ``(F,)`` m^2 of triangles ``(F, 3, 3)``."""
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    norm = np.linalg.norm(cross, axis=1)
    normal = np.divide(cross, norm[:, None], out=np.zeros_like(cross), where=norm[:, None] > 0)
    return normal, 0.5 * norm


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
    sum_normal = sum_per_cluster(face_cluster, normal * area[:, None], n_clusters)
    sum_centre = sum_per_cluster(face_cluster, centre * area[:, None], n_clusters)
    mean_centre = (sum_per_cluster(face_cluster, centre, n_clusters)
                   / np.bincount(face_cluster, minlength=n_clusters)[:, None])
    norm = np.linalg.norm(sum_normal, axis=1)
    c_normal = np.where(norm[:, None] > 0, sum_normal / np.where(norm > 0, norm, 1.0)[:, None],
                        np.array([0.0, 0.0, 1.0]))
    c_centroid = np.where(c_area[:, None] > 0, sum_centre / np.where(c_area > 0, c_area, 1.0)[:, None],
                          mean_centre)
    return c_normal, np.einsum("ij,ij->i", c_normal, c_centroid), c_area, c_centroid

"""Planar clustering of a triangle mesh (the offline phase of the placement planner).

Interface shared by the db layer and the placement planner; see ``cluster_mesh``.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np

from ..params import ClusterParams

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

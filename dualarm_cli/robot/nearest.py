"""The smallest coal distance of a set of pairs over many configurations: a broad phase, then coal on the few it leaves.

Measuring every pair at every configuration (``pinocchio.computeDistances``) spends nearly all
its time on pairs far from the nearest one. Each geometry has a bounding sphere (coal's local
AABB: its centre ``aabb_center`` in the geometry's frame and ``aabb_radius``, the radius of the
sphere through the box's corners), so ``|c_a - c_b| - r_a - r_b`` (the centres placed at the
configuration) is a lower bound of pair ``(a, b)``'s distance there. :meth:`Nearest.smallest`
computes that bound for every pair at every configuration at once, then asks coal
(``pinocchio.computeDistance``, one pair) in increasing order of the bound, and stops at the
first whose bound is ``SLACK`` above the smallest distance coal has answered so far: every pair
and configuration left is farther than that by its bound, so the answer is the same number coal
gives over them all (tests/test_nearest.py compares it with ``computeDistances`` over every pair).

Coal's GJK (the primitive shapes' pairs) warm-starts from the last answer of the same pair unless told not to, and
its answer moves with that start within its tolerance (up to ~2e-6 m measured): the broad phase asks for fewer
pairs, so its distance data measures every pair afresh (``enable_cached_gjk_guess`` off), and the answer is the
same whichever pairs and configurations came before.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin

SLACK = 1e-4      # m: far above coal's error on a distance (~1e-8 m), far below a margin


class Nearest:
    """The bounding spheres of a geometry model's geometries and the smallest distance of pairs over configurations."""

    def __init__(self, model: pin.Model, geometry_model: pin.GeometryModel):
        self.model, self.geometry_model = model, geometry_model
        self.data = model.createData()
        self.geometry_data = pin.GeometryData(geometry_model)
        with warnings.catch_warnings():      # coal 3 deprecates the flag; pinocchio's data sets it (GJK warm starts)
            warnings.simplefilter("ignore", DeprecationWarning)
            for request in self.geometry_data.distanceRequests:
                request.enable_cached_gjk_guess = False
        centres, halves, radii = [], [], []
        for g in geometry_model.geometryObjects:
            g.geometry.computeLocalAABB()
            box = g.geometry.aabb_local
            centres.append(np.asarray(g.geometry.aabb_center, dtype=float))
            halves.append((np.asarray(box.max_, dtype=float) - np.asarray(box.min_, dtype=float)) / 2)
            radii.append(float(g.geometry.aabb_radius))
        self.centres = np.array(centres).reshape(-1, 3)
        self.halves, self.radii = np.array(halves).reshape(-1, 3), np.array(radii)
        pairs = geometry_model.collisionPairs
        self.first = np.array([p.first for p in pairs], np.int64)
        self.second = np.array([p.second for p in pairs], np.int64)
        disabled = np.array([g.disableCollision for g in geometry_model.geometryObjects], bool)
        self.measured = ~(disabled[self.first] | disabled[self.second])   # computeDistances skips the others

    def smallest(self, q_full: np.ndarray, pairs: np.ndarray) -> float:
        """The smallest coal distance (m) of the collision ``pairs`` (indices) over the configurations ``q_full`` (N, nq)
        of the model (inf without a pair or a configuration), the same as ``computeDistances``' over all of them."""
        pairs = np.asarray(pairs, np.int64)
        pairs = pairs[self.measured[pairs]]
        q_full = np.atleast_2d(np.asarray(q_full, dtype=float))
        if not len(pairs) or not len(q_full):
            return math.inf
        lower = self._lower_bounds(q_full, pairs)                 # (N, P)
        order = np.argsort(lower, axis=None, kind="stable")
        best, placed = math.inf, -1
        gm, gd = self.geometry_model, self.geometry_data
        for flat in order:
            n, p = divmod(int(flat), len(pairs))
            if lower[n, p] >= best + SLACK:
                break
            if n != placed:
                pin.updateGeometryPlacements(self.model, self.data, gm, gd, q_full[n])
                placed = n
            best = min(best, pin.computeDistance(gm, gd, int(pairs[p])).min_distance)
        return best

    def _lower_bounds(self, q_full: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """``(N, P)`` a lower bound of each pair's distance at each configuration: the larger of the bounding spheres'
        and the world-aligned boxes' around the geometries' local AABBs (a table's box is its slab)."""
        geoms = np.union1d(self.first[pairs], self.second[pairs])
        column = np.full(len(self.radii), -1, np.int64)
        column[geoms] = np.arange(len(geoms))
        R = np.empty((len(q_full), len(geoms), 3, 3))
        p = np.empty((len(q_full), len(geoms), 3))
        gd = self.geometry_data
        for n, q in enumerate(q_full):
            pin.updateGeometryPlacements(self.model, self.data, self.geometry_model, gd, q)
            for i, g in enumerate(geoms):
                M = gd.oMg[int(g)]
                R[n, i], p[n, i] = M.rotation, M.translation
        centre = np.einsum("ngij,gj->ngi", R, self.centres[geoms]) + p
        half = np.einsum("ngij,gj->ngi", np.abs(R), self.halves[geoms])      # the rotated box's world-aligned box
        a, b = column[self.first[pairs]], column[self.second[pairs]]
        spheres = np.linalg.norm(centre[:, a] - centre[:, b], axis=2) - self.radii[geoms][a] - self.radii[geoms][b]
        boxes = np.linalg.norm(np.maximum(0.0, np.abs(centre[:, a] - centre[:, b]) - half[:, a] - half[:, b]), axis=2)
        return np.maximum(spheres, boxes)

"""Grasp candidates of a parallel-jaw hand on an object: planar pairs and antipodal samples.

All poses and points are in the object frame, metres. See docs/grasping.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..geometry.clusters import Clusters
from ..geometry.support import plane_basis
from ..params import GraspParams
from .jaw import measure_widths

if TYPE_CHECKING:
    import trimesh

    from ..part import Part
    from .hand import HandCollider, HandModel

PLANAR, ANTIPODAL = 0, 1
_RAY_EPS = 1e-7   # m: rays start this far inside the surface


class GraspSet(NamedTuple):
    """The grasps of one hand on one object, best first (``N`` grasps).

    - ``T_object_tool`` ``(N, 4, 4)``: the tool frame in the object frame.
    - ``width`` ``(N,)`` m: jaw width between the pads (the object's width there).
    - ``quality`` ``(N,)``: in (0, 1], higher is better.
    - ``source`` ``(N,)`` int8: ``PLANAR`` (a pair of planar clusters) or ``ANTIPODAL``.
    - ``clusters`` ``(N, 2)`` int64: the planar clusters under the ``+closing`` and
      ``-closing`` pads (-1 for antipodal grasps).
    - ``contacts`` ``(N, 2, 3)``: the pad contact centres on the object, ``+closing`` pad first.
    - ``depth`` ``(N,)`` m: how far behind the fingertips the contacts lie along the approach
      axis (the pad centre is the deepest; see :meth:`HandModel.contact_offsets`).
    """

    T_object_tool: np.ndarray
    width: np.ndarray
    quality: np.ndarray
    source: np.ndarray
    clusters: np.ndarray
    contacts: np.ndarray
    depth: np.ndarray

    @property
    def count(self) -> int:
        return int(len(self.width))

    def families(self) -> np.ndarray:
        """``(N,)`` int64: grasps with the same contacts and the same hand rotation share a number;
        they differ only in ``depth`` (the hand slid along its approach axis)."""
        if self.count == 0:
            return np.zeros(0, np.int64)
        key = np.concatenate([self.contacts.reshape(-1, 6), self.T_object_tool[:, :3, :3].reshape(-1, 9)], axis=1)
        return np.unique(key, axis=0, return_inverse=True)[1].reshape(-1).astype(np.int64)

    def take(self, index: np.ndarray) -> "GraspSet":
        """The grasps at ``index`` (an index array or a boolean mask), in that order."""
        return GraspSet(*(np.asarray(a)[index] for a in self))


def empty_grasps() -> GraspSet:
    """A grasp set with no grasps."""
    return GraspSet(np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0), np.zeros(0, np.int8),
                    np.zeros((0, 2), np.int64), np.zeros((0, 2, 3)), np.zeros(0))


class _Contacts(NamedTuple):
    """Contact pairs before the hand is placed: ``p_plus`` ``(K, 3)`` on the surface whose outward
    normal is ``closing`` ``(K, 3)``, ``p_minus`` ``(K, 3)`` across the jaw, and the clusters."""

    p_plus: np.ndarray
    p_minus: np.ndarray
    closing: np.ndarray
    clusters: np.ndarray
    source: int


def plan_grasps(part: Part, clusters: Clusters, hand: HandModel, params: GraspParams = GraspParams(), seed: int = 0,
                collider: HandCollider | None = None) -> GraspSet:
    """The collision-free grasps of ``hand`` on the ``part`` (its mesh and centre of mass), best first.

    Planar clusters with opposite normals whose distance fits the jaw give contacts on
    a grid over the overlap of the two patches; the faces that no such pair covers get
    antipodal samples (a ray through the solid along the inner normal, both contact
    normals inside the friction cone). Each contact pair is tried at
    ``params.rotations`` (antipodal: ``params.antipodal_rotations``) rotations of the
    hand about the closing axis and at ``params.pad_depths`` contact positions along the
    pads (:meth:`HandModel.contact_offsets`); the hand, opened by ``2 * params.clearance``,
    must not touch the mesh; of more than ``params.max_candidates`` candidates of one source, a
    seeded uniform draw of that many is tried (a fine mesh yields many more than the database
    keeps). When more survive than ``params.max_grasps``, a subset spread
    over the object, the approach directions and the depths is kept (see :func:`_spread`).
    ``collider``: this part's :class:`HandCollider` for ``hand`` when the caller has one
    (:meth:`HandCollider.for_hand` shares a mesh's BVH between the hands).
    """
    from .hand import HandCollider  # imported here: a command that does not build pays nothing for it (start-up)

    rng = np.random.default_rng(seed)
    usable = (hand.min_width, hand.max_width - 2 * params.clearance)
    planar = _planar_contacts(part.vertices, part.faces, clusters, usable, params)
    covered = np.isin(clusters.face_cluster, np.unique(planar.clusters))
    if collider is None:
        collider = HandCollider(hand, part)
    antipodal = _antipodal_contacts(collider.surface, ~covered, usable, params, rng)
    phase = rng.uniform(0, 2 * np.pi, len(antipodal.p_plus))
    budget = np.random.default_rng([seed, 1])           # the candidate draws: the sampling above stays as it was
    sets = [_place_hand(planar, params.rotations, np.zeros(len(planar.p_plus)), hand, collider, part.com, params,
                        budget),
            _place_hand(antipodal, params.antipodal_rotations, phase, hand, collider, part.com, params, budget)]
    grasps = GraspSet(*(np.concatenate(parts) for parts in zip(*sets)))
    grasps = grasps.take(np.argsort(-grasps.quality, kind="stable"))
    if grasps.count > params.max_grasps:
        approach = grasps.T_object_tool[:, :3, :3] @ hand.approach_axis
        spread = _spread(grasps.contacts.mean(axis=1), approach, grasps.depth, params.max_grasps,
                         params.quality_length)
        grasps = grasps.take(np.sort(spread))
    # the planar widths measured on the mesh (not the clusters' planes); a hand then touching when open is dropped
    T, width, contacts = measure_widths(part.vertices, part.faces, hand, grasps.T_object_tool, grasps.width,
                                        grasps.contacts, grasps.source == PLANAR)
    grasps = grasps._replace(T_object_tool=T, width=width, contacts=contacts)
    return grasps.take(~collider.collides(grasps.T_object_tool, grasps.width + 2 * params.clearance))


def _spread(centre: np.ndarray, approach: np.ndarray, depth: np.ndarray, k: int, length: float) -> np.ndarray:
    """Indices of ``k`` of the grasps spread out: greedy farthest-point sampling from the first.

    The distance between two grasps is the distance of their pad centres ``(N, 3)`` (m)
    plus ``length`` times the distance of their approach directions ``(N, 3)`` plus the
    difference of their depths ``(N,)`` (m).
    """
    chosen = [0]
    nearest = np.full(len(centre), np.inf)
    for _ in range(k - 1):
        last = chosen[-1]
        d = (np.linalg.norm(centre - centre[last], axis=1)
             + length * np.linalg.norm(approach - approach[last], axis=1) + np.abs(depth - depth[last]))
        nearest = np.minimum(nearest, d)
        chosen.append(int(np.argmax(nearest)))
    return np.asarray(chosen)


def _place_hand(contacts: _Contacts, rotations: int, phase: np.ndarray, hand: HandModel,
                collider: HandCollider, com: np.ndarray, params: GraspParams,
                rng: np.random.Generator) -> GraspSet:
    """Grasps at every contact pair, rotation and depth whose hand is free of the object.

    The depths of one contact pair and rotation come together, deepest first. When there are
    more than ``params.max_candidates`` of them, that many drawn uniformly (``rng``, without
    replacement, kept in that order) are the ones tried against the hand.
    """
    k = len(contacts.p_plus)
    if k == 0:
        return empty_grasps()
    offsets, depths = hand.contact_offsets(params.pad_depths, params.tip_margin)
    n = rotations * len(offsets)
    tried = np.arange(k * n)
    if len(tried) > params.max_candidates:
        tried = np.sort(rng.choice(len(tried), params.max_candidates, replace=False))
    pair, rotation, depth = tried // n, (tried % n) // len(offsets), tried % len(offsets)
    angles = phase[pair] + 2 * np.pi * rotation / rotations
    closing = contacts.closing[pair]
    u, v = np.moveaxis(plane_basis(closing), 1, 0)
    approach = np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v
    p_plus, p_minus = contacts.p_plus[pair], contacts.p_minus[pair]
    centre = (p_plus + p_minus) / 2
    width = np.einsum("ni,ni->n", p_plus - p_minus, closing)
    T = hand.tool_from_contacts(centre, closing, approach, offsets[depth])
    free = ~collider.collides(T, width + 2 * params.clearance)
    offset = centre - com
    axis_distance = np.linalg.norm(offset - np.einsum("ni,ni->n", offset, closing)[:, None] * closing, axis=1)
    quality = 1.0 / (1.0 + axis_distance / params.quality_length)
    grasps = GraspSet(T, width, quality, np.full(len(width), contacts.source, np.int8),
                      contacts.clusters[pair], np.stack([p_plus, p_minus], axis=1), depths[depth])
    return grasps.take(free)


def _planar_contacts(vertices: np.ndarray, faces: np.ndarray, clusters: Clusters,
                     widths: tuple[float, float], params: GraspParams) -> _Contacts:
    """Contact pairs on a grid over the overlap of each pair of opposite planar clusters in jaw range."""
    n, offset = clusters.normal, clusters.offset
    triangles = vertices[faces]
    members = [np.flatnonzero(clusters.face_cluster == c) for c in range(clusters.count)]
    wide = np.array([_min_width(triangles[m].reshape(-1, 3), n[c]) >= params.min_patch_width
                     for c, m in enumerate(members)], dtype=bool)
    cos_tol = np.cos(np.radians(params.opposite_angle_deg))
    found = []
    for i in range(clusters.count):
        for j in range(i + 1, clusters.count):
            if not (wide[i] and wide[j]) or n[i] @ n[j] > -cos_tol:
                continue
            if offset[i] + offset[j] <= 0:          # the solid is not between the two planes (a slot's walls)
                continue
            p_plus, p_minus = _overlap_grid(triangles[members[i]], triangles[members[j]], n[i], offset[i], n[j],
                                            offset[j], min(clusters.area[i], clusters.area[j]),
                                            params.contacts_per_pair)
            width = (p_plus - p_minus) @ n[i]
            keep = (width >= widths[0] - 1e-9) & (width <= widths[1] + 1e-9)
            if keep.any():
                found.append((p_plus[keep], p_minus[keep], i, j))
    if not found:
        return _Contacts(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2), np.int64), PLANAR)
    p_plus = np.concatenate([f[0] for f in found])
    p_minus = np.concatenate([f[1] for f in found])
    closing = np.concatenate([np.tile(n[f[2]], (len(f[0]), 1)) for f in found])
    ids = np.concatenate([np.tile([f[2], f[3]], (len(f[0]), 1)) for f in found]).astype(np.int64)
    return _Contacts(p_plus, p_minus, closing, ids, PLANAR)


def _min_width(points: np.ndarray, normal: np.ndarray, directions: int = 36) -> float:
    """Smallest extent (m) of ``points`` ``(P, 3)`` over in-plane directions of the plane with ``normal``."""
    u, v = plane_basis(normal)
    theta = np.pi * np.arange(directions) / directions
    d = np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v       # (D, 3)
    proj = points @ d.T
    return float(np.min(proj.max(axis=0) - proj.min(axis=0)))


def _overlap_grid(tri_i: np.ndarray, tri_j: np.ndarray, n_i: np.ndarray, offset_i: float, n_j: np.ndarray,
                  offset_j: float, area: float, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Grid points on patch ``i`` (triangles ``(T, 3, 3)``) whose projection along ``-n_i`` lands on patch ``j``.

    Returns the points ``(K, 3)`` on patch ``i`` and their projections ``(K, 3)`` on patch ``j``'s plane.
    The grid step makes about ``target`` points over a patch of ``area`` m^2.
    """
    basis = plane_basis(n_i)                                      # (2, 3)
    flat_i, flat_j = tri_i @ basis.T, tri_j @ basis.T             # (T, 3, 2)
    lo = np.maximum(flat_i.reshape(-1, 2).min(0), flat_j.reshape(-1, 2).min(0))
    hi = np.minimum(flat_i.reshape(-1, 2).max(0), flat_j.reshape(-1, 2).max(0))
    if np.any(hi <= lo):
        return np.zeros((0, 3)), np.zeros((0, 3))
    step = np.sqrt(area / target)
    counts = np.maximum(np.floor((hi - lo) / step).astype(int), 1)
    margin = (hi - lo - (counts - 1) * step) / 2
    gu, gv = np.meshgrid(lo[0] + margin[0] + step * np.arange(counts[0]),
                         lo[1] + margin[1] + step * np.arange(counts[1]), indexing="ij")
    grid = np.stack([gu.ravel(), gv.ravel()], axis=1)
    on_i, on_j = _in_triangles(grid, flat_i), _in_triangles(grid, flat_j)
    grid = grid[(on_i >= 0) & (on_j >= 0)]
    if len(grid) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    # lift onto plane i and project along -n_i onto plane j
    p_plus = grid @ basis + offset_i * n_i
    t = (p_plus @ n_j - offset_j) / (n_i @ n_j)
    return p_plus, p_plus - t[:, None] * n_i


def _in_triangles(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Index of a 2D triangle ``(T, 3, 2)`` containing each point ``(P, 2)``, or -1."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    v0, v1 = b - a, c - a
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    d = points[:, None, :] - a[None]                               # (P, T, 2)
    s = (d[..., 0] * v1[:, 1] - d[..., 1] * v1[:, 0]) * inv
    t = (v0[:, 0] * d[..., 1] - v0[:, 1] * d[..., 0]) * inv
    inside = ok & (s >= -1e-12) & (t >= -1e-12) & (s + t <= 1 + 1e-12)
    return np.where(inside.any(axis=1), inside.argmax(axis=1), -1)


def _antipodal_contacts(mesh: trimesh.Trimesh, faces_free: np.ndarray,
                        widths: tuple[float, float], params: GraspParams,
                        rng: np.random.Generator) -> _Contacts:
    """Antipodal contact pairs from ``params.antipodal_samples`` points on the faces where ``faces_free`` ``(F,)``.

    The points are uniform by area (``trimesh.sample``); a ray from each along the inner
    normal (``trimesh``'s ray-triangle test) finds where it leaves the solid.
    """
    none = _Contacts(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2), np.int64), ANTIPODAL)
    import trimesh

    weight = np.where(faces_free, mesh.area_faces, 0.0)
    if params.antipodal_samples == 0 or not weight.sum() > 0:
        return none
    p_plus, picked = trimesh.sample.sample_surface(mesh, params.antipodal_samples, face_weight=weight, seed=rng)
    n_plus = mesh.face_normals[picked]
    first, first_face = _first_exit(mesh, p_plus - _RAY_EPS * n_plus, -n_plus, widths[1] + _RAY_EPS)
    first += _RAY_EPS                                                # from the contact, not the ray origin
    cos_cone = np.cos(np.arctan(params.pad_friction))
    ok = np.isfinite(first) & (first >= widths[0]) & (first <= widths[1])
    ok[ok] &= np.einsum("ni,ni->n", mesh.face_normals[first_face[ok]], -n_plus[ok]) >= cos_cone
    if not ok.any():
        return none
    p_minus = p_plus[ok] - first[ok, None] * n_plus[ok]
    return _Contacts(p_plus[ok], p_minus, n_plus[ok], np.full((int(ok.sum()), 2), -1, np.int64), ANTIPODAL)


def _first_exit(mesh: trimesh.Trimesh, origins: np.ndarray, directions: np.ndarray,
                max_distance: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance ``(R,)`` along each ray (unit ``directions``) to the first triangle of ``mesh`` it meets within
    ``max_distance`` (inf if none), and that face (-1).

    The broad phase queries trimesh's r-tree of triangle boxes (``mesh.triangles_tree``) with the
    boxes of short pieces of each ray, so only the triangles near the ray are tested (trimesh's own
    ray query boxes the whole ray across the mesh: 13 million candidates for 600 rays through a
    327,680-face sphere); the narrow phase is trimesh's ray-triangle test (the plane crossing of
    ``trimesh.intersections.planes_lines``, kept when its barycentric coordinates lie in the triangle).
    """
    import trimesh

    dist = np.full(len(origins), np.inf)
    face = np.full(len(origins), -1)
    if not len(origins):
        return dist, face
    tree = mesh.triangles_tree
    edge = float(np.median(mesh.edges_unique_length)) if len(mesh.edges_unique) else max_distance
    pieces = int(np.clip(np.ceil(max_distance / max(4 * edge, 1e-4)), 1, 64))
    ends = origins[:, None] + directions[:, None] * (max_distance * np.arange(pieces + 1) / pieces)[None, :, None]
    ray_of, tri_of = [], []
    for r in range(len(origins)):
        lo, hi = np.minimum(ends[r, :-1], ends[r, 1:]), np.maximum(ends[r, :-1], ends[r, 1:])
        found = set()
        for box in np.concatenate([lo, hi], axis=1):
            found.update(tree.intersection(box))
        ray_of += [r] * len(found)
        tri_of += sorted(found)
    if not tri_of:
        return dist, face
    ray_of, tri_of = np.asarray(ray_of), np.asarray(tri_of)
    location, valid = trimesh.intersections.planes_lines(
        plane_origins=mesh.triangles[tri_of, 0], plane_normals=mesh.face_normals[tri_of],
        line_origins=origins[ray_of], line_directions=directions[ray_of])
    ray_of, tri_of = ray_of[valid], tri_of[valid]
    barycentric = trimesh.triangles.points_to_barycentric(mesh.triangles[tri_of], location)
    t = np.einsum("ni,ni->n", location - origins[ray_of], directions[ray_of])
    hit = np.all((barycentric > -1e-12) & (barycentric < 1 + 1e-12), axis=1) & (t > 0) & (t <= max_distance)
    ray_of, tri_of, t = ray_of[hit], tri_of[hit], t[hit]
    if not len(t):
        return dist, face
    order = np.lexsort((tri_of, t, ray_of))                # per ray: nearest first, lower face on a tie
    ray_of, tri_of, t = ray_of[order], tri_of[order], t[order]
    first = np.flatnonzero(np.r_[True, ray_of[1:] != ray_of[:-1]])
    dist[ray_of[first]], face[ray_of[first]] = t[first], tri_of[first]
    return dist, face

"""The three tests of the placement planner (Harada, Sec. II) and the geometry they share.

- :func:`convexity_test`: can an object patch and an environment patch touch over an
  area at all? Decided from their Convexity tags and areas, before any collision query.
- Poses: :func:`aligned_poses` puts an object patch on an environment patch (touching
  exactly), :func:`second_contact_slides` moves an object along its support until it
  rests against a second cluster.
- The Contact and Stability Tests are the one contact model of the planners,
  :meth:`dualarm_cli.geometry.contact.Fixtures.judge` (signed gaps from coal, the
  touching set, the friction-cone equilibrium LP).

Everything here works in the environment's frame (metres); ``T_env_object`` places
the object in it and ``gravity_env`` is gravity's direction there.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import trimesh

from ..geometry.clusters import Clusters
from ..geometry.support import convex_hull_2d, inside_loops, plane_basis
from ..params import PlaceParams


class Patch(NamedTuple):
    """A planar patch of a body's surface, in the body's frame (metres).

    ``cluster``: its cluster id (-1 for a convex-hull facet that spans several clusters
    or none, such as the facet across an L-bracket's inner corner). ``R_body_patch``
    ``(3, 3)``: columns ``d`` (the direction of the patch's longest boundary edge), ``e``
    and ``n`` (the plane normal, out of the solid), ``d x e = n``. ``origin`` ``(3,)``: a
    point of the plane. ``loops``: boundary loops ``[(B, 2), ...]`` in the ``(d, e)``
    coordinates about ``origin``. ``area`` m^2; ``convexity`` 1 convex, 0 flat, -1 concave.
    """

    cluster: int
    R_body_patch: np.ndarray
    origin: np.ndarray
    loops: tuple
    area: float
    convexity: int

    @property
    def normal(self) -> np.ndarray:
        return self.R_body_patch[:, 2]

    @property
    def offset(self) -> float:
        return float(self.normal @ self.origin)

    def to_2d(self, points: np.ndarray) -> np.ndarray:
        """In-plane coordinates ``(P, 2)`` of body-frame ``points`` (P, 3)."""
        return (points - self.origin) @ self.R_body_patch[:, :2]

    def boundary(self) -> np.ndarray:
        """The boundary points ``(B, 3)`` in the body's frame."""
        return np.vstack([self.origin + loop @ self.R_body_patch[:, :2].T for loop in self.loops])


def make_patch(cluster: int, normal: np.ndarray, loops_3d: list[np.ndarray], area: float,
               convexity: int) -> Patch:
    """A :class:`Patch` from a unit ``normal`` and boundary loops ``[(B, 3), ...]`` on its plane."""
    normal = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    points = np.vstack(loops_3d)
    origin = points.mean(axis=0)
    origin = origin - normal * (normal @ origin - float(np.median(points @ normal)))
    best, direction = -1.0, None
    for loop in loops_3d:
        edges = np.roll(loop, -1, axis=0) - loop
        edges -= np.outer(edges @ normal, normal)
        lengths = np.linalg.norm(edges, axis=1)
        k = int(np.argmax(lengths))
        if lengths[k] > best + 1e-9:
            best, direction = lengths[k], edges[k] / lengths[k]
    e = np.cross(normal, direction)
    R = np.column_stack([direction, e, normal])
    loops = tuple((loop - origin) @ R[:, :2] for loop in loops_3d)
    return Patch(int(cluster), R, origin, loops, float(area), int(convexity))


def cluster_patches(clusters: Clusters, ids: np.ndarray) -> list[Patch]:
    """Patches of the clusters ``ids`` (those with a boundary)."""
    patches = []
    for c in ids:
        loops = clusters.boundary_loops(int(c))
        if loops and sum(len(loop) for loop in loops) >= 3:
            patches.append(make_patch(int(c), clusters.normal[c], loops, clusters.area[c], clusters.convexity[c]))
    return patches


def object_supports(hull: trimesh.Trimesh, clusters: Clusters, params: PlaceParams = PlaceParams()) -> list[Patch]:
    """The planes an object can rest on: the facets of its convex ``hull`` and its other Contacting clusters.

    A hull facet is what touches a flat support however many clusters (or none) lie on
    it, so it stands for them, convex, with the id of the largest cluster in its plane
    (-1 if none). Contacting clusters off the hull (a notch's floor, an inner face)
    keep their own tags.
    """
    groups = [list(f) for f in hull.facets]
    in_facet = np.zeros(len(hull.faces), dtype=bool)
    for g in groups:
        in_facet[g] = True
    groups += [[int(f)] for f in np.flatnonzero(~in_facet)]
    patches, hull_planes = [], []
    tol = params.plane_tolerance
    for g in groups:
        normal = hull.face_normals[g[0]]
        offset = float(normal @ hull.vertices[hull.faces[g[0]][0]])
        if len(g) == 1:
            loop = hull.vertices[hull.faces[g[0]]]          # a lone triangle is its own outline
        else:
            corners = hull.vertices[np.unique(hull.faces[g])]
            basis = plane_basis(normal)
            loop = convex_hull_2d(corners @ basis.T) @ basis + normal * offset
        coplanar = np.flatnonzero((clusters.normal @ normal > np.cos(params.coplanar_angle))
                                  & (np.abs(clusters.offset - offset) < tol))
        cluster = int(coplanar[np.argmax(clusters.area[coplanar])]) if len(coplanar) else -1
        patches.append(make_patch(cluster, normal, [loop], float(hull.area_faces[g].sum()), 1))
        hull_planes.append((normal, offset))
    normals = np.array([n for n, _ in hull_planes])
    offsets = np.array([o for _, o in hull_planes])
    off_hull = [c for c in np.flatnonzero(clusters.contacting)
                if not np.any((normals @ clusters.normal[c] > np.cos(params.coplanar_angle))
                              & (np.abs(offsets - clusters.offset[c]) < tol))]
    return patches + cluster_patches(clusters, np.array(off_hull, dtype=int))


def convexity_test(object_patch: Patch, env_patch: Patch) -> bool:
    """Can the two patches touch over an area? (Harada's Convexity Test.)

    A concave patch is surrounded by its body's surface rising above its plane, so it
    can only be touched over an area by a patch that is not concave and fits in it
    (no larger in area): two concave patches never touch; a concave notch floor never
    reaches a large convex table top; a part's face fits a tray floor only if smaller.
    """
    if object_patch.convexity < 0 and env_patch.convexity < 0:
        return False
    if object_patch.convexity < 0:
        return env_patch.area <= object_patch.area
    if env_patch.convexity < 0:
        return object_patch.area <= env_patch.area
    return True


def aligned_poses(object_patch: Patch, env_patch: Patch, angles: np.ndarray, points_env: np.ndarray,
                  com_object: np.ndarray) -> np.ndarray:
    """Poses ``T_env_object`` ``(A * P, 4, 4)`` with the object patch lying on the environment patch (touching).

    For each of ``angles`` (A,) (rad: the object patch's ``d`` axis turned from the
    environment patch's ``d`` axis about its normal) and each of ``points_env`` (P, 3)
    (the centre of mass projects onto the environment plane at the point's projection);
    angle-major order.
    """
    d_env, e_env, n_env = env_patch.R_body_patch.T
    d = np.cos(angles)[:, None] * d_env + np.sin(angles)[:, None] * e_env          # (A, 3)
    target = np.stack([d, np.cross(-n_env, d), np.tile(-n_env, (len(angles), 1))], axis=2)  # (A, 3, 3)
    R_env_object = target @ object_patch.R_body_patch.T
    in_plane = np.eye(3) - np.outer(n_env, n_env)
    lift = n_env * (env_patch.offset + object_patch.offset)
    offsets = (points_env[None, :, :] - (R_env_object @ com_object)[:, None, :]) @ in_plane + lift  # (A, P, 3)
    T = np.zeros((len(angles), len(points_env), 4, 4))
    T[:, :, :3, :3] = R_env_object[:, None]
    T[:, :, :3, 3] = offsets
    T[:, :, 3, 3] = 1.0
    return T.reshape(-1, 4, 4)


def second_contact_slides(T_env_object: np.ndarray, hull_vertices: np.ndarray, com_object: np.ndarray,
                          support: Patch, seconds: list[Patch], max_slide: float) -> tuple[np.ndarray, np.ndarray]:
    """Slide each pose ``T_env_object`` (N, 4, 4) along ``support``'s plane until the object rests
    against each of ``seconds``' planes (touching it); returns the slid poses ``(M, 4, 4)`` and the
    normal ``(M, 3)`` of the second plane each rests against.

    ``hull_vertices`` (H, 3): the object's convex-hull vertices (object frame). A pose
    moves towards a second plane if the object is clear of it, away if it overlaps it. A
    second plane gives no pose when it is parallel to the support, when the centre of
    mass is behind it (the far side of a wall) or when the slide would exceed
    ``max_slide`` (m).
    """
    if not seconds:
        return np.zeros((0, 4, 4)), np.zeros((0, 3))
    n_support = support.normal
    normals = np.array([w.normal for w in seconds])                          # (W, 3)
    offsets = np.array([w.offset for w in seconds])
    toward = -(normals - np.outer(normals @ n_support, n_support))
    reach = np.linalg.norm(toward, axis=1)
    R, t = T_env_object[:, :3, :3], T_env_object[:, :3, 3]
    com = R @ com_object + t                                                 # (N, 3)
    hull = np.einsum("nij,hj->nhi", R, hull_vertices) + t[:, None, :]        # (N, H, 3)
    clearance = np.min(hull @ normals.T, axis=1) - offsets                   # (N, W)
    shift = clearance / np.maximum(reach, 1e-12)
    ok = (reach > 1e-6) & (com @ normals.T - offsets > 0) & (np.abs(shift) <= max_slide)
    pose, wall = np.nonzero(ok)
    slid = T_env_object[pose].copy()
    slid[:, :3, 3] += shift[pose, wall][:, None] * (toward / np.maximum(reach, 1e-12)[:, None])[wall]
    return slid, normals[wall]


def standing_margin(patch: Patch, com_object: np.ndarray) -> float:
    """How far (m) the centre of mass ``com_object`` (3,), projected along the patch's normal, lies
    inside the patch's region; negative outside.

    Positive means the object standing on this patch on a level plane is statically stable
    (conservatively: the support polygon is the region's convex hull). The planner tries such
    pairs first among candidates equally near the point.
    """
    uv = patch.to_2d(np.asarray(com_object, dtype=float)[None])
    gap = _boundary_gap(patch, uv)
    return gap if inside_loops(uv, list(patch.loops))[0] else -gap


def hull_margin(patch: Patch, com_object: np.ndarray) -> float:
    """How far (m) the centre of mass ``com_object`` (3,), projected along the patch's normal, lies inside the
    convex hull of the patch's region (negative outside): a bound on the stability margin of the object touching
    a level plane with this patch alone, whose contacts lie in the patch."""
    from scipy.spatial import ConvexHull

    points = np.vstack(patch.loops)
    uv = patch.to_2d(np.asarray(com_object, dtype=float)[None])[0]
    hull = ConvexHull(points)
    return float(-np.max(hull.equations[:, :2] @ uv + hull.equations[:, 2]))


def patch_distance(patch: Patch, point: np.ndarray) -> float:
    """Distance (m) from ``point`` (3,) to the patch's region of its plane."""
    height = float(patch.normal @ point - patch.offset)
    uv = patch.to_2d(point[None])
    if inside_loops(uv, list(patch.loops))[0]:
        return abs(height)
    return float(np.hypot(height, _boundary_gap(patch, uv)))


def _boundary_gap(patch: Patch, uv: np.ndarray) -> float:
    """In-plane distance (m) from the point ``uv`` (1, 2) to the nearest edge of the patch's loops."""
    gaps = []
    for loop in patch.loops:
        a, b = loop, np.roll(loop, -1, axis=0)
        edge = b - a
        s = np.clip(np.einsum("ij,ij->i", uv - a, edge) / np.maximum(np.einsum("ij,ij->i", edge, edge), 1e-300), 0, 1)
        gaps.append(np.min(np.linalg.norm(a + s[:, None] * edge - uv, axis=1)))
    return float(min(gaps))

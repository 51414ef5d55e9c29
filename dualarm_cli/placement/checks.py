"""The three tests of the placement planner (Harada, Sec. II) and the geometry they share.

- :func:`convexity_test`: can an object patch and an environment patch touch over an
  area at all? Decided from their Convexity tags and areas, before any collision query.
- The Contact Test: :func:`contact_points` (which points of the object touch which
  environment surfaces, within a tolerance) and :func:`collides` (FCL: does the
  placed object overlap the environment). `second_contact_slides` moves an
  object along its support until it rests against a second cluster.
- The Stability Test: :func:`stability`, the friction-cone equilibrium LP of
  :mod:`dualarm_cli.geometry.support` on the contacts, plus the support-polygon margin.

Everything here works in the environment's frame (metres); ``T_env_object`` places
the object in it and ``gravity_env`` is gravity's direction there.
"""

from __future__ import annotations

from typing import NamedTuple

import fcl
import numpy as np
import trimesh

from ..geometry.clusters import Clusters
from ..geometry.support import convex_hull_2d, inside_loops, plane_basis, static_equilibrium, support_margin
from ..params import PlaceParams
from ..poses import transform_points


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
    tol = params.contact_tolerance
    for g in groups:
        normal = hull.face_normals[g[0]]
        offset = float(normal @ hull.vertices[hull.faces[g[0]][0]])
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
                  com_object: np.ndarray, gap: float) -> np.ndarray:
    """Poses ``T_env_object`` ``(A * P, 4, 4)`` with the object patch facing the environment patch ``gap`` above it.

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
    lift = n_env * (env_patch.offset + gap + object_patch.offset)
    offsets = (points_env[None, :, :] - (R_env_object @ com_object)[:, None, :]) @ in_plane + lift  # (A, P, 3)
    T = np.zeros((len(angles), len(points_env), 4, 4))
    T[:, :, :3, :3] = R_env_object[:, None]
    T[:, :, :3, 3] = offsets
    T[:, :, 3, 3] = 1.0
    return T.reshape(-1, 4, 4)


def second_contact_slides(T_env_object: np.ndarray, hull_vertices: np.ndarray, com_object: np.ndarray,
                          support: Patch, seconds: list[Patch], gap: float, max_slide: float) -> np.ndarray:
    """Slide each pose ``T_env_object`` (N, 4, 4) along ``support``'s plane until the object rests
    ``gap`` off each of ``seconds``' planes; returns the slid poses ``(M, 4, 4)``.

    ``hull_vertices`` (H, 3): the object's convex-hull vertices (object frame). A pose
    moves towards a second plane if the object is clear of it, away if it overlaps it. A
    second plane gives no pose when it is parallel to the support, when the centre of
    mass is behind it (the far side of a wall) or when the slide would exceed
    ``max_slide`` (m).
    """
    if not seconds:
        return np.zeros((0, 4, 4))
    n_support = support.normal
    normals = np.array([w.normal for w in seconds])                          # (W, 3)
    offsets = np.array([w.offset for w in seconds])
    toward = -(normals - np.outer(normals @ n_support, n_support))
    reach = np.linalg.norm(toward, axis=1)
    R, t = T_env_object[:, :3, :3], T_env_object[:, :3, 3]
    com = R @ com_object + t                                                 # (N, 3)
    hull = np.einsum("nij,hj->nhi", R, hull_vertices) + t[:, None, :]        # (N, H, 3)
    clearance = np.min(hull @ normals.T, axis=1) - offsets                   # (N, W)
    shift = (clearance - gap) / np.maximum(reach, 1e-12)
    ok = (reach > 1e-6) & (com @ normals.T - offsets > 0) & (np.abs(shift) <= max_slide)
    pose, wall = np.nonzero(ok)
    slid = T_env_object[pose].copy()
    slid[:, :3, 3] += shift[pose, wall][:, None] * (toward / np.maximum(reach, 1e-12)[:, None])[wall]
    return slid


class Contacts(NamedTuple):
    """Where a placed object touches the environment (environment frame, metres).

    ``points`` ``(P, 3)``; ``normals`` ``(P, 3)`` unit, the direction of the contact force
    on the object; ``env_cluster`` ``(P,)`` the environment cluster touched (for an
    environment corner on an object face: the cluster that corner bounds).
    """

    points: np.ndarray
    normals: np.ndarray
    env_cluster: np.ndarray


class PatchSet(NamedTuple):
    """Patches stacked for vectorised plane tests: ``normals`` ``(K, 3)``, ``offsets`` ``(K,)``,
    all boundary ``corners`` ``(B, 3)`` and the index ``corner_patch`` ``(B,)`` of their patch."""

    patches: list
    normals: np.ndarray
    offsets: np.ndarray
    corners: np.ndarray
    corner_patch: np.ndarray


def patch_set(patches: list[Patch]) -> PatchSet:
    """Stack ``patches`` into a :class:`PatchSet`."""
    if not patches:
        return PatchSet([], np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), np.zeros(0, dtype=int))
    corners = [p.boundary() for p in patches]
    return PatchSet(list(patches), np.array([p.normal for p in patches]), np.array([p.offset for p in patches]),
                    np.vstack(corners), np.repeat(np.arange(len(patches)), [len(c) for c in corners]))


def _touching(points: np.ndarray, patches: PatchSet, tolerance: float):
    """Yield ``(patch, points_2d, which)`` for each patch that some of ``points`` (P, 3) lie on
    (within ``tolerance`` of its plane, inside its loops); ``which`` indexes those points."""
    if len(points) == 0 or not patches.patches:
        return
    near = np.abs(points @ patches.normals.T - patches.offsets) <= tolerance   # (P, K)
    for k in np.flatnonzero(near.any(axis=0)):
        patch = patches.patches[k]
        which = np.flatnonzero(near[:, k])
        uv = patch.to_2d(points[which])
        inside = inside_loops(uv, list(patch.loops))
        if np.any(inside):
            yield patch, uv[inside], which[inside]


def contact_points(T_env_object: np.ndarray, vertices: np.ndarray, object_patches: PatchSet,
                   env_patches: PatchSet, tolerance: float) -> Contacts:
    """The contacts of the object (``vertices`` (V, 3), object frame) placed at ``T_env_object``.

    Three kinds, each reduced to the corners of its contact polygon: object vertices
    within ``tolerance`` of an environment patch and inside it, environment boundary
    corners within ``tolerance`` of an object patch and inside it (an object face
    resting on a rim or an edge), and the points where the boundaries of a face-to-face
    contact cross (so that two overlapping patches give the corners of their
    intersection, not only the corners of each that lie inside the other).
    """
    points, normals, clusters = [], [], []

    def add(uv: np.ndarray, patch: Patch, to_env: np.ndarray, force: np.ndarray, env_cluster: np.ndarray):
        corners = convex_hull_2d(uv)
        body = patch.origin + corners @ patch.R_body_patch[:, :2].T
        points.append(transform_points(to_env, body))
        normals.append(np.tile(force, (len(body), 1)))
        clusters.append(np.full(len(body), env_cluster))

    for patch, uv, _ in _touching(transform_points(T_env_object, vertices), env_patches, tolerance):
        add(uv, patch, np.eye(4), patch.normal, patch.cluster)
    for patch, uv in _edge_crossings(T_env_object, object_patches, env_patches, tolerance):
        add(uv, patch, np.eye(4), patch.normal, patch.cluster)
    R, t = T_env_object[:3, :3], T_env_object[:3, 3]
    for patch, uv, which in _touching((env_patches.corners - t) @ R, object_patches, tolerance):
        owners = env_patches.corner_patch[which]
        for k in np.unique(owners):
            add(uv[owners == k], patch, T_env_object, -(R @ patch.normal), env_patches.patches[k].cluster)
    if not points:
        return Contacts(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=int))
    return Contacts(np.vstack(points), np.vstack(normals), np.concatenate(clusters))


def _edge_crossings(T_env_object: np.ndarray, object_patches: PatchSet, env_patches: PatchSet,
                    tolerance: float, facing_angle: float = 0.01):
    """Yield ``(env_patch, uv (P, 2))``: where the boundary of an object patch lying face to face
    on an environment patch (opposite normals within ``facing_angle`` rad, planes within
    ``tolerance``) crosses the environment patch's boundary, in that patch's coordinates."""
    if not object_patches.patches or not env_patches.patches:
        return
    R, t = T_env_object[:3, :3], T_env_object[:3, 3]
    normals_env = object_patches.normals @ R.T                       # (J, 3) object normals, env frame
    offsets_env = object_patches.offsets + normals_env @ t            # planes n . x = offset, env frame
    facing = normals_env @ env_patches.normals.T < -np.cos(facing_angle)
    coplanar = np.abs(offsets_env[:, None] + env_patches.offsets[None, :]) <= tolerance
    for j, k in np.argwhere(facing & coplanar):
        env_patch = env_patches.patches[k]
        object_patch = object_patches.patches[j]
        object_loops = [env_patch.to_2d(transform_points(T_env_object, object_patch.origin
                                                         + loop @ object_patch.R_body_patch[:, :2].T))
                        for loop in object_patch.loops]
        uv = segment_crossings(_segments(object_loops), _segments(env_patch.loops))
        if len(uv):
            yield env_patch, uv


def _segments(loops) -> np.ndarray:
    """The edges ``(E, 2, 2)`` of closed 2-D loops ``[(B, 2), ...]``."""
    return np.concatenate([np.stack([loop, np.roll(loop, -1, axis=0)], axis=1) for loop in loops])


def segment_crossings(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The points ``(P, 2)`` where segments ``a`` (A, 2, 2) cross segments ``b`` (B, 2, 2) (parallel pairs skipped)."""
    p, r = a[:, None, 0], (a[:, 1] - a[:, 0])[:, None]               # (A, 1, 2)
    q, w = b[None, :, 0], (b[:, 1] - b[:, 0])[None]                   # (1, B, 2)
    denom = r[..., 0] * w[..., 1] - r[..., 1] * w[..., 0]             # (A, B)
    qp = q - p
    ok = np.abs(denom) > 1e-12 * np.linalg.norm(r, axis=-1) * np.linalg.norm(w, axis=-1)
    safe = np.where(ok, denom, 1.0)
    s = (qp[..., 0] * w[..., 1] - qp[..., 1] * w[..., 0]) / safe
    u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / safe
    hit = ok & (s >= 0) & (s <= 1) & (u >= 0) & (u <= 1)
    return (p + s[..., None] * r)[hit]


def patch_distance(patch: Patch, point: np.ndarray) -> float:
    """Distance (m) from ``point`` (3,) to the patch's region of its plane."""
    height = float(patch.normal @ point - patch.offset)
    uv = patch.to_2d(point[None])
    if inside_loops(uv, list(patch.loops))[0]:
        return abs(height)
    gaps = []
    for loop in patch.loops:
        a, b = loop, np.roll(loop, -1, axis=0)
        edge = b - a
        s = np.clip(np.einsum("ij,ij->i", uv - a, edge) / np.maximum(np.einsum("ij,ij->i", edge, edge), 1e-300), 0, 1)
        gaps.append(np.min(np.linalg.norm(a + s[:, None] * edge - uv, axis=1)))
    return float(np.hypot(height, min(gaps)))


def bvh(vertices: np.ndarray, faces: np.ndarray) -> fcl.CollisionObject:
    """An FCL collision object: the mesh's bounding-volume hierarchy, at the identity."""
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int32))
    model.endModel()
    return fcl.CollisionObject(model, fcl.Transform())


def collides(env: fcl.CollisionObject, body: fcl.CollisionObject, T_env_object: np.ndarray) -> bool:
    """FCL: does ``body`` placed at ``T_env_object`` overlap ``env`` (at the identity)?"""
    body.setTransform(fcl.Transform(T_env_object[:3, :3], T_env_object[:3, 3]))
    result = fcl.CollisionResult()
    fcl.collide(env, body, fcl.CollisionRequest(), result)
    return bool(result.is_collision)


class Stability(NamedTuple):
    """Stability Test result: ``feasible`` equilibrium with ``robustness`` (see
    :class:`~dualarm_cli.geometry.support.Equilibrium`) and ``margin`` (m), the support
    polygon margin of the centre of mass seen along gravity."""

    stable: bool
    robustness: float
    margin: float


def stability(contacts: Contacts, com_env: np.ndarray, mass: float, gravity_env: np.ndarray,
              params: PlaceParams = PlaceParams()) -> Stability:
    """Static equilibrium under gravity (unit direction ``gravity_env``) with friction ``params.friction``."""
    margin = support_margin(contacts.points, com_env, gravity_env).margin
    eq = static_equilibrium(contacts.points, contacts.normals, com_env, mass, params.friction,
                            params.friction_edges, gravity=9.80665 * np.asarray(gravity_env),
                            force_cap=params.force_cap)
    # The tolerance absorbs LP round-off: a centre of mass exactly above an edge is in equilibrium.
    return Stability(eq.feasible and eq.robustness >= params.min_robustness - 1e-9, eq.robustness, margin)

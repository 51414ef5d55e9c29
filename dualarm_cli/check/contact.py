"""The validator's own resting contact and static equilibrium (issue 11's definitions, code of its own).

*Gap.* The smallest signed gap between the object and a fixture: python-fcl's distance when
they are apart; when they overlap, minus the depth of the deepest vertex of one inside the
other (trimesh's signed distance of the object's vertices to the fixture and of the fixture's
vertices near the object to the object).

*Touching set.* Every object triangle is clipped against every nearby fixture triangle: the
part of it that lies over that triangle (inside the prism its edges span along its normal) and
within ``band`` of the smallest gap along its normal (a slab ``gap +- band`` above its plane).
The corners of these convex pieces are contact points pushing along the fixture triangle's
normal; the fixture's vertices within the band of the object's surface are contact points too,
pushing along the normal of the object face they touch. A face lying on a face thus gives its
overlap polygon (overhangs and edge crossings included), an edge or a vertex a sliver around it.

*Equilibrium.* Non-negative least squares (``scipy.optimize.nnls``): the contact forces are
non-negative combinations of the generators of each friction cone (an inscribed pyramid of
``edges`` sides), and the object is in equilibrium when some combination cancels gravity's
wrench exactly (residual below ``tolerance`` weights; torques are divided by the object's size
so that both parts count alike). Unlike an LP with a force cap, it puts no bound on the forces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.optimize import nnls

from .world import World


@dataclass(frozen=True)
class Rest:
    """How the object touches the fixtures: ``gap`` (m, negative when sunk), the touching fixtures,
    contact ``points`` (K, 3) and the unit ``normals`` (K, 3) along which each pushes on the object."""

    gap: float
    fixtures: tuple[str, ...]
    points: np.ndarray
    normals: np.ndarray


def fixture_gap(world: World, k: int, object_world: trimesh.Trimesh) -> float:
    """The signed gap (m) between the object (placed in ``world`` and given in world coordinates) and fixture ``k``."""
    distance = world.object_fixture_distance(k)
    if distance > 0 and k not in world.object_fixture_collisions():
        return distance
    fixture = world.fixtures[k].mesh
    depth = np.max(trimesh.proximity.signed_distance(fixture, object_world.vertices), initial=0.0)
    lo, hi = object_world.bounds
    near = fixture.vertices[np.all((fixture.vertices >= lo - 1e-3) & (fixture.vertices <= hi + 1e-3), axis=1)]
    if len(near):
        depth = max(depth, float(np.max(trimesh.proximity.signed_distance(object_world, near), initial=0.0)))
    return -float(depth)


def resting_contact(world: World, T_world_object: np.ndarray, band: float, reach: float = 0.01) -> Rest:
    """The gap and touching set of the object at ``T_world_object`` against fixtures within ``reach`` (m)."""
    world.place_object(T_world_object)
    object_world = world.object.mesh.copy()
    object_world.apply_transform(T_world_object)
    gaps = {}
    for k in range(len(world.fixtures)):
        if world.object_fixture_distance(k) <= reach:
            gaps[k] = fixture_gap(world, k, object_world)
    if not gaps:
        return Rest(np.inf, (), np.zeros((0, 3)), np.zeros((0, 3)))
    gap = min(gaps.values())
    touching = [k for k, g in gaps.items() if g <= gap + band]
    points, normals = [], []
    for k in touching:
        p, n = _touching_points(object_world, world.fixtures[k].mesh, gap - band, gap + band)
        points.append(p)
        normals.append(n)
    points, normals = np.vstack(points), np.vstack(normals)
    if len(points):
        _, keep = np.unique(np.round(np.hstack([points, normals]), 9), axis=0, return_index=True)
        points, normals = points[np.sort(keep)], normals[np.sort(keep)]
    return Rest(gap, tuple(world.fixtures[k].name for k in touching), points, normals)


def _touching_points(obj: trimesh.Trimesh, fixture: trimesh.Trimesh, low: float, high: float):
    margin = max(abs(low), abs(high)) + 1e-6
    o_tri, f_tri = obj.triangles, fixture.triangles
    o_lo, o_hi = o_tri.min(1) - margin, o_tri.max(1) + margin
    f_lo, f_hi = f_tri.min(1), f_tri.max(1)
    near = np.flatnonzero(np.all((f_hi >= o_lo.min(0)) & (f_lo <= o_hi.max(0)), axis=1))
    f_of, o_of = _box_pairs(f_lo[near], f_hi[near], o_lo, o_hi)
    f_of = near[f_of]
    # the prism over each fixture triangle (inward edge normals), then the slab above its plane: (K, 5) planes
    n = fixture.face_normals[f_of]
    a, b, c = (f_tri[f_of, i] for i in range(3))
    normals = [np.cross(n, q - p) for p, q in ((a, b), (b, c), (c, a))] + [n, -n]
    offsets = [np.einsum("ki,ki->k", e, p) for e, p in zip(normals[:3], (a, b, c))]
    offsets += [np.einsum("ki,ki->k", n, a) + low, -np.einsum("ki,ki->k", n, a) - high]
    polygon, count = np.zeros((len(f_of), 8, 3)), np.full(len(f_of), 3)
    polygon[:, :3] = o_tri[o_of]
    for normal, offset in zip(normals, offsets):
        polygon, count = _clip(polygon, count, normal, offset)
    keep = np.arange(polygon.shape[1])[None] < count[:, None]
    points = list(polygon[keep])
    normals = list(np.repeat(n, count, axis=0))
    lo, hi = obj.bounds
    inside_box = np.all((fixture.vertices >= lo - 1e-3) & (fixture.vertices <= hi + 1e-3), axis=1)
    candidates = fixture.vertices[inside_box]
    if len(candidates):
        _, _, triangle = trimesh.proximity.closest_point(obj, candidates)
        gap = -trimesh.proximity.signed_distance(obj, candidates)
        on = (gap >= low) & (gap <= high)
        points += list(candidates[on])
        normals += list(-obj.face_normals[triangle[on]])
    return np.array(points).reshape(-1, 3), np.array(normals).reshape(-1, 3)


def _box_pairs(a_lo: np.ndarray, a_hi: np.ndarray, b_lo: np.ndarray, b_hi: np.ndarray,
               block: int = 4_000_000) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)`` of overlapping boxes ``a`` ``(A, 3)`` and ``b`` ``(B, 3)``, ``i`` major, ``j`` ascending."""
    rows = max(1, block // max(len(b_lo), 1))
    found_i, found_j = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for start in range(0, len(a_lo), rows):
        overlap = np.all((b_hi[None] >= a_lo[start:start + rows, None]) & (b_lo[None] <= a_hi[start:start + rows, None]),
                         axis=2)
        i, j = np.nonzero(overlap)
        found_i.append(i + start)
        found_j.append(j)
    return np.concatenate(found_i), np.concatenate(found_j)


def _clip(polygon: np.ndarray, count: np.ndarray, normal: np.ndarray, offset: np.ndarray):
    """The parts of convex polygons where ``normal . x >= offset`` (Sutherland-Hodgman, all at once).

    ``polygon`` ``(K, M, 3)`` holds ``count`` ``(K,)`` corners each, in order; ``normal`` ``(K, 3)``,
    ``offset`` ``(K,)``. Returns the clipped polygons (same layout; an empty one has count 0).
    """
    k, m = polygon.shape[:2]
    slot = np.arange(m)[None]
    valid = slot < count[:, None]
    following = np.where(slot + 1 < count[:, None], slot + 1, 0)
    q = np.take_along_axis(polygon, following[..., None], axis=1)
    dp = np.einsum("kmi,ki->km", polygon, normal) - offset[:, None]
    dq = np.einsum("kmi,ki->km", q, normal) - offset[:, None]
    keep_p = valid & (dp >= 0)
    cross = valid & ((dp >= 0) != (dq >= 0))
    t = np.where(cross, dp / np.where(cross, dp - dq, 1.0), 0.0)
    crossing = polygon + (q - polygon) * t[..., None]
    # each corner emits itself (if kept) then the crossing of its edge (if any): the order of the polygon
    emitted = np.stack([polygon, crossing], axis=2).reshape(k, 2 * m, 3)
    emit = np.stack([keep_p, cross], axis=2).reshape(k, 2 * m)
    order = np.argsort(~emit, axis=1, kind="stable")
    out = np.take_along_axis(emitted, order[..., None], axis=1)[:, :m]
    return out, np.minimum(emit.sum(axis=1), m)


def equilibrium(points: np.ndarray, normals: np.ndarray, com: np.ndarray, friction: float, size: float,
                edges: int = 16) -> float:
    """The residual (in weights) of the best non-negative contact forces against gravity; 0 means equilibrium.

    ``points`` (K, 3) and ``normals`` (K, 3) world frame (m), ``com`` (3,), ``size`` (m) scales torques.
    """
    if not len(points):
        return 1.0
    helper = np.where(np.abs(normals[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    t1 = np.cross(normals, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    angles = 2 * np.pi * np.arange(edges) / edges
    generators = (normals[:, None, :] + friction * (np.cos(angles)[None, :, None] * t1[:, None, :]
                                                     + np.sin(angles)[None, :, None] * t2[:, None, :]))
    generators = generators.reshape(-1, 3)
    arms = np.repeat(points - com, edges, axis=0)
    A = np.vstack([generators.T, np.cross(arms, generators).T / size])
    b = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])      # the contact forces carry one weight, with no torque
    _, residual = nnls(A, b, maxiter=50 * A.shape[1])
    return float(residual)

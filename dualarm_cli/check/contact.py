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
    points, normals = [], []
    for f in near:
        n = fixture.face_normals[f]
        a, b, c = f_tri[f]
        # the prism over the fixture triangle (inward edge normals), then the slab above its plane
        planes = [(np.cross(n, q - p), float(np.cross(n, q - p) @ p)) for p, q in ((a, b), (b, c), (c, a))]
        planes += [(n, float(n @ a) + low), (-n, -float(n @ a) - high)]
        overlapping = np.flatnonzero(np.all((o_hi >= f_lo[f]) & (o_lo <= f_hi[f]), axis=1))
        for o in overlapping:
            polygon = list(o_tri[o])
            for normal, offset in planes:
                polygon = _clip(polygon, normal, offset)
                if not polygon:
                    break
            points += polygon
            normals += [n] * len(polygon)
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


def _clip(polygon: list, normal: np.ndarray, offset: float) -> list:
    """The part of a convex polygon (list of (3,) points) where ``normal . x >= offset`` (Sutherland-Hodgman)."""
    out = []
    for i, p in enumerate(polygon):
        q = polygon[(i + 1) % len(polygon)]
        dp, dq = float(normal @ p) - offset, float(normal @ q) - offset
        if dp >= 0:
            out.append(p)
        if (dp >= 0) != (dq >= 0):
            out.append(p + (q - p) * (dp / (dp - dq)))
    return out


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

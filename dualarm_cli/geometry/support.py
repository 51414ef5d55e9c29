"""Support polygons and static equilibrium of a rigid body resting on contacts.

Pure functions on numpy arrays (metres, kilograms, newtons). Two questions:

- :func:`support_margin`: the signed distance from the centre of mass's projection
  along gravity to the nearest edge of the support polygon (the convex hull of the
  contact points projected the same way); positive inside. On a flat support this is
  the whole stability test.
- :func:`static_equilibrium`: do contact forces inside linearised Coulomb friction
  cones exist that balance gravity's force and its torque about the centre of mass?
  A linear program (``scipy.optimize.linprog``, HiGHS). It is the right test where the
  contacts are not coplanar: a V-groove, a slot, a wall.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..params import FRICTION_CONE_EDGES

STANDARD_GRAVITY = 9.80665  # m/s^2


class SupportPolygon(NamedTuple):
    """Support polygon of contacts seen along gravity.

    ``polygon`` ``(H, 2)``: hull vertices counter-clockwise in the plane basis ``basis``
    ``(2, 3)`` (rows ``u``, ``v`` with ``u x v = -gravity direction``); ``com_2d`` ``(2,)``:
    the centre of mass in that basis; ``margin`` (m): distance from ``com_2d`` to the
    nearest polygon edge, positive inside, negative (minus the distance to the polygon)
    outside or when the contacts are collinear.
    """

    polygon: np.ndarray
    basis: np.ndarray
    com_2d: np.ndarray
    margin: float


class Equilibrium(NamedTuple):
    """Result of the equilibrium linear program.

    ``feasible``: forces exist. ``robustness``: the smallest friction-pyramid generator
    coefficient, as a fraction of an even share of the weight (1 = every generator of
    every contact carries the same load; 0 = some contact is unloaded or at the edge of
    its cone; -inf when infeasible). ``forces`` ``(P, 3)`` (N): the contact forces on the
    body at the optimum (zeros when infeasible).
    """

    feasible: bool
    robustness: float
    forces: np.ndarray


def plane_basis(normal: np.ndarray) -> np.ndarray:
    """Orthonormal bases ``(..., 2, 3)`` (rows ``u``, ``v``, ``u x v = n``) of the planes with normals ``(..., 3)``."""
    normal = np.asarray(normal, dtype=float)
    normal = normal / np.linalg.norm(normal, axis=-1, keepdims=True)
    helper = np.where(np.abs(normal[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    u = np.cross(helper, normal)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    return np.stack([u, np.cross(normal, u)], axis=-2)


def hull_indices_2d(points: np.ndarray) -> np.ndarray:
    """Indices of the convex hull's corners of ``(P, 2)`` points, counter-clockwise (scipy's ``ConvexHull``).

    Degenerate input (collinear points, one point) gives the two ends of the segment or one index.
    """
    from scipy.spatial import ConvexHull, QhullError  # imported here, as linprog below (start-up)

    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(points) >= 3:
        try:
            return ConvexHull(points).vertices           # counter-clockwise for 2-D input
        except QhullError:
            pass
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    centred = points - points.mean(axis=0)
    along = centred @ np.linalg.svd(centred, full_matrices=False)[2][0] if np.any(centred) else np.zeros(len(points))
    return np.unique([int(np.argmin(along)), int(np.argmax(along))])


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Convex hull ``(H, 2)`` of ``(P, 2)`` points, counter-clockwise; a segment's ends or one point if degenerate."""
    points = np.unique(np.asarray(points, dtype=float).reshape(-1, 2), axis=0)
    return points[hull_indices_2d(points)]


def polygon_margin(polygon: np.ndarray, point: np.ndarray) -> float:
    """Signed distance (m) from ``point`` (2,) to the boundary of a convex CCW ``polygon`` (H, 2), positive inside.

    A polygon of fewer than 3 vertices has no inside: the result is minus the distance
    to the segment or point.
    """
    polygon = np.asarray(polygon, dtype=float)
    point = np.asarray(point, dtype=float)
    if len(polygon) == 0:
        return -np.inf
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    edge = b - a
    length2 = np.einsum("ij,ij->i", edge, edge)
    s = np.clip(np.einsum("ij,ij->i", point - a, edge) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    distance = float(np.min(np.linalg.norm(a + s[:, None] * edge - point, axis=1)))
    if len(polygon) < 3:
        return -distance
    cross = edge[:, 0] * (point[1] - a[:, 1]) - edge[:, 1] * (point[0] - a[:, 0])
    return distance if np.all(cross >= 0) else -distance


def support_margin(points: np.ndarray, com: np.ndarray,
                   gravity: np.ndarray = (0.0, 0.0, -1.0)) -> SupportPolygon:
    """Support polygon of contact ``points`` (P, 3) seen along ``gravity`` (3,), and the margin of ``com`` (3,)."""
    basis = plane_basis(-np.asarray(gravity, dtype=float))
    pts_2d = np.asarray(points, dtype=float) @ basis.T
    com_2d = np.asarray(com, dtype=float) @ basis.T
    polygon = convex_hull_2d(pts_2d)
    return SupportPolygon(polygon, basis, com_2d, polygon_margin(polygon, com_2d))


def friction_pyramid(normals: np.ndarray, mu: float, edges: int) -> np.ndarray:
    """Generators ``(P, edges, 3)`` of the linearised friction cones at contacts with unit ``normals`` (P, 3).

    ``normals`` point into the body (the direction of the normal force on it). The
    generators lie on the cone's surface (``n + mu t_k`` with unit tangents ``t_k``
    evenly spaced), so the pyramid is inscribed in the cone: conservative.
    """
    normals = np.asarray(normals, dtype=float)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    basis = plane_basis(normals)                                            # (P, 2, 3)
    angles = 2.0 * np.pi * np.arange(edges) / edges
    tangents = (np.cos(angles)[None, :, None] * basis[:, None, 0, :]
                + np.sin(angles)[None, :, None] * basis[:, None, 1, :])     # (P, edges, 3)
    return normals[:, None, :] + mu * tangents


def static_equilibrium(points: np.ndarray, normals: np.ndarray, com: np.ndarray, mass: float,
                       mu: float, edges: int = FRICTION_CONE_EDGES,
                       gravity: np.ndarray = (0.0, 0.0, -STANDARD_GRAVITY), force_cap: float = 4.0) -> Equilibrium:
    """Static equilibrium of a body of ``mass`` (kg) with centre of mass ``com`` (3,) on point contacts.

    ``points`` (P, 3) are the contact points and ``normals`` (P, 3) the contact normals
    pointing into the body; ``mu`` the Coulomb friction coefficient; ``edges`` the
    number of generators of each friction pyramid; ``gravity`` (3,) in m/s^2.
    The linear program is :func:`equilibrium_lp`.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    count = len(points)
    if count == 0:
        return Equilibrium(False, -np.inf, np.zeros((0, 3)))
    gravity = np.asarray(gravity, dtype=float)
    weight = mass * float(np.linalg.norm(gravity))
    generators = friction_pyramid(normals, mu, edges).reshape(-1, 3)  # (P * edges, 3)
    arms = np.repeat(points - np.asarray(com, dtype=float), edges, axis=0)
    x = equilibrium_lp(generators, arms, -gravity / np.linalg.norm(gravity), force_cap)
    if x is None:
        return Equilibrium(False, -np.inf, np.zeros((count, 3)))
    n = len(generators)
    forces = (x[:n, None] * generators).reshape(count, edges, 3).sum(axis=1) * weight
    return Equilibrium(True, float(x[-1] * n), forces)


def equilibrium_lp(generators: np.ndarray, arms: np.ndarray, lift: np.ndarray, force_cap: float,
                   a_extra: np.ndarray | None = None, b_extra: np.ndarray | None = None) -> np.ndarray | None:
    """The one equilibrium linear program of the house: resting placements and two-handed holds.

    ``generators`` ``(n, 3)``: friction-pyramid generators (unit normal part each, see
    :func:`friction_pyramid`) applied at ``arms`` ``(n, 3)`` m from the centre of mass;
    ``lift`` ``(3,)``: the force (in weights) the contacts must supply, minus gravity's unit
    direction. Solves for coefficients ``lambda >= 0`` (forces in weights: the equations are
    O(1) whatever the mass) with ``sum lambda_k g_k = lift`` and ``sum arm_k x lambda_k g_k = 0``,
    maximising the smallest coefficient ``t`` under a cap on the total normal force
    (``force_cap`` weights; it bounds the internal squeezing forces that walls or pads facing each
    other allow) and the optional rows ``a_extra`` ``(m, n + 1)`` ``<= b_extra`` ``(m,)`` (the last
    column is ``t``'s). Returns ``x`` ``(n + 1,)`` (the coefficients, then ``t``), or None when
    infeasible. scipy's HiGHS.
    """
    from scipy.optimize import linprog  # imported here: reading a database pays nothing for it (start-up)

    n = len(generators)
    a_eq = np.hstack([np.vstack([generators.T, np.cross(arms, generators).T]), np.zeros((6, 1))])   # (6, n + 1)
    b_eq = np.concatenate([lift, np.zeros(3)])
    extra = [] if a_extra is None else [a_extra]
    a_ub = np.vstack([np.hstack([-np.eye(n), np.ones((n, 1))]),        # t <= lambda_k
                      *extra,
                      np.concatenate([np.ones(n), [0.0]])[None, :]])     # sum lambda <= cap
    b_ub = np.concatenate([np.zeros(n), *([] if b_extra is None else [b_extra]), [force_cap]])
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    bounds = [(0.0, None)] * n + [(None, None)]
    result = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")
    return result.x if result.status == 0 else None


def inside_loops(points: np.ndarray, loops: list[np.ndarray]) -> np.ndarray:
    """Even-odd rule: which of ``points`` (P, 2) lie inside the region bounded by ``loops`` [(B, 2), ...].

    Outer boundaries and holes alike are loops; a point inside a hole is outside. Written here,
    not as matplotlib's ``Path.contains_points``: that ORs the subpaths of a compound path (a hole
    counts as inside; matplotlib issue 32329), and importing ``matplotlib.path`` costs 0.3 s, on
    every ``plan-place``.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    inside = np.zeros(len(points), dtype=bool)
    x, y = points[:, 0:1], points[:, 1:2]
    for loop in loops:
        a = np.asarray(loop, dtype=float)
        b = np.roll(a, -1, axis=0)
        straddles = (a[None, :, 1] > y) != (b[None, :, 1] > y)
        dy = np.where(b[:, 1] == a[:, 1], 1.0, b[:, 1] - a[:, 1])
        x_cross = a[None, :, 0] + (y - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / dy[None, :]
        inside ^= (np.count_nonzero(straddles & (x < x_cross), axis=1) % 2).astype(bool)
    return inside

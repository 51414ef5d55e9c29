"""The one contact model: where a resting object touches the fixtures, and how deep it sinks into them.

Every placement the planners judge goes through here: ``plan-place`` (its Contact and
Stability Tests) and ``plan-pickplace`` (the start, the goal, the table placements).
See docs/placement.md, "The contact model". All lengths in metres, one frame for all.

The question is answered with signed gaps, not booleans:

1. Broad phase: the fixtures whose bounding boxes come within a margin of the object's.
2. Narrow phase: coal's BVH traversal (``coal.collide`` with a security margin) gives the
   pairs of an object triangle and a fixture triangle that come within the margin.
3. For each pair whose triangles face each other, the *piece* of one triangle that lies
   over the other (inside the prism the other sweeps along its normal) is cut out by
   polygon clipping, both ways (an object face over a fixture face; a fixture rim under an
   object face). The signed distance of a piece's corners to the other triangle's plane is
   the gap there: positive above the fixture's surface, negative inside it.
4. The object's *gap* is the smallest of these; ``-gap`` is how deep it sinks. The margin
   grows (touching band, sink allowance) until it holds the deepest piece (or, deeper than the allowance, coal's distance from the object's vertices inside a
   fixture to its surface), so the depth is exact however deep the object sinks.
5. The *touching set* is the corners of the pieces (vertices of either body over the
   other's faces, and the points where their edges cross) within ``band`` of the smallest
   gap: the object as if lifted out by its sink. Only corners count, so a curved part
   standing on one vertex touches at that vertex, not on a disc the band would cut; an
   edge crossing counts where it touches (within 1 um of the smallest gap), so the
   internal edges of a tessellated table add no support. These points, each with the direction the fixture
   can push the object along (the fixture face's normal, or minus the object face's), are
   the contacts of the friction-cone equilibrium (:func:`dualarm_cli.geometry.support.static_equilibrium`).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import coal
import numpy as np

from ..params import ContactParams
from .bvh import coal_mesh
from .support import STANDARD_GRAVITY, Equilibrium, hull_indices_2d, plane_basis, static_equilibrium, support_margin

_ROUND_OFF = 1e-7  # m: gaps this close to a bound are on it (float32 STL coordinates are good to ~3e-8 m)
_CROSSING_TOUCH = 1e-6  # m: an edge crossing counts in the touching set this close to the smallest gap
_MIN_MARGIN = 1e-6    # m: a centre of mass this close to the edge of a flat support polygon of no area ...
_MIN_AREA = 1e-8      # m^2: ... (less than 0.1 x 0.1 mm: a vertex or an edge) is balanced there, not resting
_FACING = 0.05         # triangles face each other when their normals' dot product is below -_FACING (3 deg off edge-on)
_PRISM_SLACK = _ROUND_OFF  # m: the prism over a triangle is widened by this (points on its edges belong to it)
_MAX_PAIRS = 1 << 20  # triangle pairs one coal query may report
_HULL_CORNERS = 16      # at most this many contacts per direction bucket: the hull's extreme corners
_DIRECTION_BUCKET = 0.2  # contact directions in one bucket of this size (~11 deg) share one hull (reduce_contacts)


class Surface(NamedTuple):
    """A fixture's surface: ``name``, ``vertices`` (V, 3) m in the query frame, ``faces`` (F, 3) counter-clockwise."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray


class Contact(NamedTuple):
    """The object against the fixtures at one pose (the query frame, metres).

    ``gap``: the smallest signed gap to any fixture (negative: the object sinks in by
    ``-gap``; ``inf``: no fixture within reach). ``fixture_gap`` ``(K,)``: the same per
    fixture. The touching set (the points within ``band`` of ``gap``): ``points`` ``(P, 3)``,
    ``normals`` ``(P, 3)`` unit (the direction a fixture can push the object there),
    ``fixture`` ``(P,)`` and ``face`` ``(P,)`` (the fixture and its triangle touched).
    """

    gap: float
    fixture_gap: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    fixture: np.ndarray
    face: np.ndarray


class Rest(NamedTuple):
    """A verdict on a resting object: ``ok``, the ``reason`` when not, the :class:`Contact`, the
    equilibrium LP's result (None when not reached) and the support-polygon ``margin`` (m)."""

    ok: bool
    reason: str
    contact: Contact
    equilibrium: Equilibrium | None
    margin: float


def clip_polygons(poly: np.ndarray, count: np.ndarray, normal: np.ndarray,
                  offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The part of each convex polygon where ``normal . x <= offset`` (Sutherland-Hodgman, batched).

    ``poly`` ``(N, K, 3)`` holds ``count`` ``(N,)`` corners each (the rest is padding);
    ``normal`` ``(N, 3)``, ``offset`` ``(N,)``. Returns ``(N, K + 1, 3)`` and the new counts.
    """
    n, k = poly.shape[:2]
    rows = np.arange(n)[:, None]
    slot = np.arange(k)[None, :]
    active = slot < count[:, None]
    nxt = np.where(slot + 1 < count[:, None], slot + 1, 0)                  # the next corner, cyclic
    d = np.einsum("nkj,nj->nk", poly, normal) - offset[:, None]
    dn = d[rows, nxt]
    inside = active & (d <= 0)
    cross = active & (((d < 0) & (dn > 0)) | ((d > 0) & (dn < 0)))
    t = np.where(cross, d / np.where(cross, d - dn, 1.0), 0.0)
    between = poly + t[..., None] * (poly[rows, nxt] - poly)
    # each corner gives itself (if inside) then the crossing on its edge (if any), in order
    candidates = np.stack([poly, between], axis=2).reshape(n, 2 * k, 3)
    keep = np.stack([inside, cross], axis=2).reshape(n, 2 * k)
    order = np.argsort(~keep, axis=1, kind="stable")[:, :k + 1]
    out = np.take_along_axis(candidates, order[..., None], axis=1)
    size = keep.sum(axis=1)
    out[np.arange(k + 1)[None, :] >= size[:, None]] = 0.0
    return out, size


def pieces_over(tri: np.ndarray, base: np.ndarray, base_normal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The piece of each triangle ``tri`` (N, 3, 3) over the triangle ``base`` (N, 3, 3) of unit normal ``base_normal`` (N, 3).

    "Over" is inside the prism that ``base`` sweeps along its normal. Returns the pieces
    ``(N, 6, 3)``, their corner counts ``(N,)`` (0: none) and the signed distance ``(N, 6)``
    of each corner to ``base``'s plane (positive on the side its normal points to).
    """
    poly = np.concatenate([tri, np.zeros((len(tri), 3, 3))], axis=1)[:, :3]
    count = np.full(len(tri), 3, dtype=np.int64)
    for i in range(3):
        edge = base[:, (i + 1) % 3] - base[:, i]
        inward = _cross(base_normal, edge)
        inward /= np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-300)
        poly, count = clip_polygons(poly, count, -inward, -np.einsum("nj,nj->n", inward, base[:, i]) + _PRISM_SLACK)
    s = np.einsum("nkj,nj->nk", poly, base_normal) - np.einsum("nj,nj->n", base_normal, base[:, 0])[:, None]
    return poly, count, s


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise cross products of ``(N, 3)`` arrays (np.cross without its axis handling, which costs here)."""
    return np.stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1], u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                     u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]], axis=1)


def touches(contact: Contact, params: ContactParams) -> bool:
    """Does the object touch the fixtures: its smallest gap at most ``params.band`` (to float round-off:
    a pose written as "0.1 mm above the table" touches with a band of 0.1 mm)?"""
    return contact.gap <= params.band + _ROUND_OFF


def vertex_faces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """``(V, k)``: the faces around each vertex of a mesh with ``faces`` (F, 3), padded with -1 (trimesh's
    ``Trimesh.vertex_faces``, without importing trimesh at start-up)."""
    flat = np.asarray(faces, dtype=np.int64).ravel()
    count = np.bincount(flat, minlength=n_vertices)
    order = np.argsort(flat, kind="stable")
    out = np.full((n_vertices, max(int(count.max(initial=0)), 1)), -1, dtype=np.int64)
    out[flat[order], np.arange(len(flat)) - np.repeat(np.cumsum(count) - count, count)] = order // 3
    return out


def triangle_normals(triangles: np.ndarray) -> np.ndarray:
    """Unit normals ``(N, 3)`` of counter-clockwise triangles ``(N, 3, 3)`` (zero for a degenerate one)."""
    n = _cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def reduce_contacts(points: np.ndarray, normals: np.ndarray, *extra: np.ndarray) -> tuple[np.ndarray, ...]:
    """The contacts that matter for equilibrium: per contact direction, the corners of the points' convex hull
    seen along it. ``points``, ``normals`` ``(P, 3)``; ``extra`` arrays ``(P,)`` are kept alongside."""
    if len(points) == 0:
        return (points, normals, *extra)
    keys = np.round(normals / _DIRECTION_BUCKET)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    group = group.reshape(-1)
    keep = []
    for g in np.unique(group):
        idx = np.flatnonzero(group == g)
        idx = idx[np.unique(np.round(points[idx], 9), axis=0, return_index=True)[1]]
        if len(idx) > 3:
            idx = idx[hull_indices_2d(points[idx] @ plane_basis(normals[idx[0]]).T)]
            if len(idx) > _HULL_CORNERS:   # the hull's extreme corners in evenly spaced directions (inscribed)
                uv = points[idx] @ plane_basis(normals[idx[0]]).T
                angle = 2.0 * np.pi * np.arange(_HULL_CORNERS) / _HULL_CORNERS
                idx = idx[np.unique(np.argmax(uv @ np.stack([np.cos(angle), np.sin(angle)]), axis=0))]
        keep.append(idx)
    keep = np.sort(np.concatenate(keep))
    return (points[keep], normals[keep], *(e[keep] for e in extra))


class Fixtures:
    """The fixtures' coal BVHs and the object's, for contact queries at many object poses.

    ``surfaces``: the fixtures, in the query frame (the world for plan-pickplace, the
    environment's frame for plan-place); ``object_vertices`` (V, 3), ``object_faces`` (F, 3)
    in the object's frame.
    """

    def __init__(self, surfaces: Sequence[Surface], object_vertices: np.ndarray, object_faces: np.ndarray):
        self.names = tuple(s.name for s in surfaces)
        self._bvh = [coal_mesh(s.vertices, s.faces) for s in surfaces]
        self._tri = [np.asarray(s.vertices, dtype=float)[np.asarray(s.faces)] for s in surfaces]
        self._normal = [triangle_normals(t) for t in self._tri]
        self._faces = [np.asarray(s.faces) for s in surfaces]
        self._vertex_faces = [vertex_faces(s.faces, len(s.vertices)) for s in surfaces]
        self._box = np.array([[np.min(s.vertices, axis=0), np.max(s.vertices, axis=0)] for s in surfaces]).reshape(-1, 2, 3)
        self._vertices = np.asarray(object_vertices, dtype=float)
        self._object_tri = self._vertices[np.asarray(object_faces)]
        self._object_normal = triangle_normals(self._object_tri)
        self._object_bvh = coal_mesh(object_vertices, object_faces)
        self._object_faces = np.asarray(object_faces)
        self._object_vertex_faces = vertex_faces(object_faces, len(object_vertices))

    def contact(self, T_frame_object: np.ndarray, params: ContactParams = ContactParams(),
                exact_depth: bool = True) -> Contact:
        """Where the object at ``T_frame_object`` (4, 4) touches the fixtures, and its gap (see :class:`Contact`).

        An object deeper in a fixture than the sink allowance has no touching set; its depth is exact
        (coal's distance from each of its vertices inside the fixture to the fixture's surface) with
        ``exact_depth``, else a lower bound (more than the allowance), which is all a search needs.
        """
        R, t = T_frame_object[:3, :3], T_frame_object[:3, 3]
        placed = self._vertices @ R.T + t
        box = np.array([placed.min(axis=0), placed.max(axis=0)])
        tf = coal.Transform3s(np.ascontiguousarray(R), np.ascontiguousarray(t))
        margins = (2.0 * params.band + 1e-7, params.sink_allowance + 2.0 * params.band + 1e-7)
        near = np.flatnonzero(np.all(self._box[:, 0] <= box[1] + margins[0], axis=1)
                              & np.all(self._box[:, 1] >= box[0] - margins[0], axis=1))
        fixture_gap = np.full(len(self.names), np.inf)
        pieces = []
        for k in near:
            for margin in margins:
                piece, overlaps, crossing = self._pieces(k, tf, R, t, margin,
                                                         np.inf if exact_depth else params.sink_allowance + _ROUND_OFF)
                # Exact once the margin holds the deepest facing piece and it explains how deep crossing faces
                # reach; clear (or touching edge to edge) when nothing faces the object within the margin and
                # coal finds no overlap. Otherwise a larger margin finds the faces the object sinks behind.
                exact = ((piece is not None and piece.gap > -margin and crossing <= max(-piece.gap, 0.0) + params.band)
                         or (piece is None and not overlaps))
                if exact:
                    break
                if not exact_depth and (crossing > params.sink_allowance + _ROUND_OFF or
                                        (piece is not None and piece.gap < -params.sink_allowance - _ROUND_OFF)):
                    break            # deeper than the allowance already: a search needs no more
            if exact and piece is not None:
                pieces.append(piece)
                fixture_gap[k] = piece.gap
            elif not exact:          # deeper than the allowance: how deep?
                depth = max(crossing, margin, -piece.gap if piece is not None else 0.0)
                if exact_depth:   # (at least the margin: the object overlaps the fixture beyond it)
                    inside = placed[np.all((placed >= self._box[k, 0]) & (placed <= self._box[k, 1]), axis=1)]
                    depth = max(crossing, margin, self._inside_depth(inside, self._bvh[k], coal.Transform3s(), self._tri[k],
                                                             self._normal[k], self._vertex_faces[k], self._faces[k]))
                fixture_gap[k] = -depth
        if np.any(fixture_gap < -params.sink_allowance - _ROUND_OFF):
            empty = np.zeros((0, 3))
            return Contact(float(fixture_gap.min()), fixture_gap, empty, empty, np.zeros(0, np.int64),
                           np.zeros(0, np.int64))
        if not pieces:
            gap = self._distances(tf)
            fixture_gap = np.minimum(fixture_gap, gap)
            empty = np.zeros((0, 3))
            return Contact(float(fixture_gap.min(initial=np.inf)), fixture_gap, empty, empty,
                           np.zeros(0, np.int64), np.zeros(0, np.int64))
        gap = float(fixture_gap.min())
        points, normals, fixture, face = [], [], [], []
        for piece in pieces:
            # the corners (object and fixture vertices over the other's faces, edge crossings) within the band
            # (a corner cut by the other's edges counts only where it touches: an edge crossing a table's
            # diagonal a little above it is no support)
            near = np.where(piece.vertex, piece.s <= gap + params.band + _ROUND_OFF, piece.s <= gap + _CROSSING_TOUCH)
            rows, slots = np.nonzero((np.arange(piece.poly.shape[1])[None, :] < piece.count[:, None]) & near)
            points.append(piece.poly[rows, slots])
            normals.append(piece.push[rows])
            fixture.append(np.full(len(rows), piece.fixture))
            face.append(piece.face[rows])
        points, normals, fixture, face = reduce_contacts(np.vstack(points), np.vstack(normals),
                                                         np.concatenate(fixture), np.concatenate(face))
        return Contact(gap, fixture_gap, points, normals, fixture, face)

    def overlaps(self, T_frame_object: np.ndarray, shift: np.ndarray = np.zeros(3)) -> bool:
        """Does the object at ``T_frame_object`` moved by ``shift`` (3,) m overlap or touch a fixture? (coal's
        boolean collision, cheap: a search moves a candidate off the planes it put it against by more
        than the sink allowance, and one that still overlaps sinks in deeper somewhere.)"""
        tf = coal.Transform3s(np.ascontiguousarray(T_frame_object[:3, :3]),
                              np.ascontiguousarray(T_frame_object[:3, 3] + shift))
        request = coal.CollisionRequest()
        for bvh in self._bvh:
            result = coal.CollisionResult()
            if coal.collide(self._object_bvh, tf, bvh, coal.Transform3s(), request, result):
                return True
        return False

    def judge(self, T_frame_object: np.ndarray, com_object: np.ndarray, mass: float,
              params: ContactParams = ContactParams(), must_rest: bool = True,
              gravity: np.ndarray = (0.0, 0.0, -1.0), exact_depth: bool = True, forces: bool = True) -> Rest:
        """Is the object at ``T_frame_object`` an allowed rest? The one test of every placement.

        Always: it sinks into no fixture deeper than ``params.sink_allowance``. With
        ``must_rest`` (a goal, a placement; a start may hover): it touches (gap at most
        ``params.band``) and the touching set holds it in static equilibrium under gravity
        (unit direction ``gravity``; ``com_object`` (3,) object frame, ``mass`` kg) with
        friction ``params.friction``. ``exact_depth``: see :meth:`contact`.

        ``forces`` False: the verdict only, where it needs no LP: every contact can push straight
        against gravity (its normal within the inscribed cone of its friction pyramid) and the
        centre of mass lies over their polygon, so forces along gravity alone balance it and the
        LP would find them (``equilibrium`` None then; the robustness and forces need the LP).
        """
        contact = self.contact(T_frame_object, params, exact_depth)
        if contact.gap < -params.sink_allowance:
            k = int(np.argmin(contact.fixture_gap))
            depth = f"{-contact.fixture_gap[k] * 1000:.2f} mm" if exact_depth else "more"
            return Rest(False, f"sinks {depth} into fixture {self.names[k]} (more than "
                        f"the {params.sink_allowance * 1000:g} mm sink allowance)", contact, None, -np.inf)
        if not must_rest:
            return Rest(True, "", contact, None, np.nan)
        if not touches(contact, params):
            where = "no fixture" if not np.isfinite(contact.gap) else \
                f"fixture {self.names[int(np.argmin(contact.fixture_gap))]}"
            return Rest(False, f"does not touch the fixtures (it hovers {contact.gap * 1000:.2f} mm above {where}, "
                        f"more than the {params.band * 1000:g} mm touching band)", contact, None, -np.inf)
        com = T_frame_object[:3, :3] @ np.asarray(com_object, dtype=float) + T_frame_object[:3, 3]
        gravity = np.asarray(gravity, dtype=float)
        polygon = support_margin(contact.points, com, gravity)
        margin = polygon.margin
        height = contact.points @ -gravity
        balanced = margin < _MIN_MARGIN and _area(polygon.polygon) < _MIN_AREA
        if ((margin < -_ROUND_OFF or balanced) and np.all(contact.normals @ -gravity > 0.0)
                and len(height) and np.ptp(height) <= params.band + _ROUND_OFF):
            # every contact pushes up and all lie at one height: equilibrium needs the centre of mass over
            # their polygon (the LP would say the same, slower); a part balanced on one vertex or one edge
            # (a polygon of no area, the centre of mass on it) topples
            return Rest(False, self._unstable(contact, params), contact, None, margin)
        if not forces and margin > _ROUND_OFF and len(height):
            # the inscribed cone of a pyramid of `edges` generators n + mu t_k: half-angle atan(mu cos(pi / edges))
            cone = np.cos(np.arctan(params.friction * np.cos(np.pi / params.friction_edges)))
            if np.all(contact.normals @ -gravity > cone + _ROUND_OFF):
                return Rest(True, "", contact, None, margin)
        eq = static_equilibrium(contact.points, contact.normals, com, mass, params.friction, params.friction_edges,
                                gravity=STANDARD_GRAVITY * gravity, force_cap=params.force_cap)
        if not eq.feasible:
            return Rest(False, self._unstable(contact, params), contact, eq, margin)
        return Rest(True, "", contact, eq, margin)

    @staticmethod
    def _unstable(contact: Contact, params: ContactParams) -> str:
        return (f"does not rest stably: it touches the fixtures at {len(contact.points)} points (within "
                f"{params.band * 1000:g} mm of its lowest) and no contact forces inside the friction cones "
                f"(mu {params.friction:g}) balance gravity")

    def _pieces(self, k: int, tf: coal.Transform3s, R: np.ndarray, t: np.ndarray, margin: float,
                depth_limit: float = np.inf) -> tuple[_Pieces | None, bool, float]:
        """The pieces of the object over fixture ``k``'s faces and of its faces under the object's, within
        ``margin``; whether coal finds the object touching or overlapping the fixture; and how deep (m) the
        faces that cross each other without facing (a side face through the table top) reach behind one
        another, which no facing piece within the margin may leave unexplained (measured up to
        ``depth_limit``; not measured when the facing pieces already reach beyond the margin)."""
        request = coal.CollisionRequest(coal.CollisionRequestFlag.CONTACT, _MAX_PAIRS)
        request.security_margin = margin
        result = coal.CollisionResult()
        coal.collide(self._object_bvh, tf, self._bvh[k], coal.Transform3s(), request, result)
        contacts = result.getContacts()
        if not contacts:
            return None, False, 0.0
        found = np.array([(c.b1, c.b2, c.penetration_depth) for c in contacts])
        meets = found[:, 2] <= 0.0                     # coal: the triangles' distance, or <= 0 where they meet
        a, b = found[:, 0].astype(np.int64), found[:, 1].astype(np.int64)
        object_tri = self._object_tri[a] @ R.T + t
        object_normal = self._object_normal[a] @ R.T
        fixture_tri, fixture_normal = self._tri[k][b], self._normal[k][b]
        facing = np.einsum("nj,nj->n", object_normal, fixture_normal) < -_FACING
        if np.isfinite(depth_limit) and np.any(facing):
            # a search only asks "deeper than the limit?": an object vertex that far behind a facing fixture
            # face, over it, answers without clipping
            deep = _corners_behind(object_tri[facing], fixture_tri[facing], fixture_normal[facing], depth_limit)
            if len(deep):
                return None, True, 2.0 * depth_limit
        piece = self._facing_pieces(k, object_tri[facing], object_normal[facing], fixture_tri[facing],
                                    fixture_normal[facing], b[facing]) if np.any(facing) else None
        crossing = meets & ~facing
        depth = 0.0
        if np.any(crossing) and (piece is None or piece.gap > -margin):
            # corners of a crossing face behind the other face, over it: how deep inside?
            behind_object = _corners_behind(object_tri[crossing], fixture_tri[crossing], fixture_normal[crossing], margin)
            depth = self._inside_depth(behind_object, self._bvh[k], coal.Transform3s(), self._tri[k],
                                       self._normal[k], self._vertex_faces[k], self._faces[k], depth_limit)
            if depth <= depth_limit:
                behind_fixture = _corners_behind(fixture_tri[crossing], object_tri[crossing], object_normal[crossing],
                                                 margin)
                depth = max(depth, self._inside_depth(behind_fixture, self._object_bvh, tf, self._object_tri @ R.T + t,
                                                      self._object_normal @ R.T, self._object_vertex_faces,
                                                      self._object_faces, depth_limit))
        return piece, bool(meets.any()), depth

    @staticmethod
    def _facing_pieces(k: int, object_tri: np.ndarray, object_normal: np.ndarray, fixture_tri: np.ndarray,
                       fixture_normal: np.ndarray, b: np.ndarray) -> _Pieces | None:
        """The pieces of facing triangle pairs (world triangles and unit normals, fixture face indices ``b``)."""
        # the object's faces over the fixture's (pushed along the fixture's normal), and the fixture's
        # faces under the object's (a rim, an edge: pushed against the object face's normal), in one batch
        n = len(object_tri)
        tri, base = np.concatenate([object_tri, fixture_tri]), np.concatenate([fixture_tri, object_tri])
        poly, count, s = pieces_over(tri, base, np.concatenate([fixture_normal, object_normal]))
        valid = np.arange(poly.shape[1])[None, :] < count[:, None]
        if not valid.any():
            return None
        keep = count > 0
        # the gap: from the object's corners over the fixture's faces (exact distances to the surface under
        # them); the fixture's corners under the object's faces only where none lies over a fixture face
        # (a knife edge, a rim's corner), as inside the object they measure to one face, maybe not the nearest
        up = (np.arange(len(poly)) < n)[:, None] & valid
        gap = float(np.min(s[up] if np.any(up) else s[valid]))
        return _Pieces(poly[keep], count[keep], s[keep], _is_corner_of(poly, tri)[keep],
                       np.concatenate([fixture_normal, -object_normal])[keep], k, np.concatenate([b, b])[keep], gap)

    @staticmethod
    def _inside_depth(points: np.ndarray, bvh, tf: coal.Transform3s, triangles: np.ndarray, normals: np.ndarray,
                      vertex_faces: np.ndarray, faces: np.ndarray, limit: float = np.inf) -> float:
        """How deep (m) the deepest of ``points`` (P, 3) lies inside the mesh ``bvh`` placed at ``tf``
        (``triangles`` (F, 3, 3) and unit ``normals`` (F, 3) in the query frame, ``faces`` (F, 3) and
        :func:`vertex_faces`): coal's distance to the nearest surface point, inside where the point
        lies behind the face through that point it is most clearly behind or in front of (the faces around
        an edge or a corner disagree only where one of them is edge-on). Stops once deeper than ``limit``."""
        import trimesh.triangles  # imported where it is used: building the contact model needs no trimesh (start-up)

        depth = 0.0
        dot = coal.Sphere(0.0)
        for p in points:
            result = coal.DistanceResult()
            d = coal.distance(bvh, tf, dot, coal.Transform3s(np.eye(3), p), coal.DistanceRequest(), result)
            if result.b1 < 0 or d <= depth:
                continue
            around = np.unique(vertex_faces[faces[result.b1]])
            around = around[around >= 0]
            q = trimesh.triangles.closest_point(triangles[around], np.tile(p, (len(around), 1)))
            on = np.linalg.norm(q - p, axis=1) <= d + 1e-9
            side = np.einsum("nj,nj->n", p - q[on], normals[around[on]])
            if len(side) and side[np.argmax(np.abs(side))] < 0.0:
                depth = float(d)
                if depth > limit:
                    break
        return depth

    def _distances(self, tf: coal.Transform3s) -> np.ndarray:
        """``(K,)`` coal's distance from the object to each fixture (0 where they overlap)."""
        out = np.full(len(self.names), np.inf)
        for k, bvh in enumerate(self._bvh):
            result = coal.DistanceResult()
            out[k] = max(coal.distance(self._object_bvh, tf, bvh, coal.Transform3s(), coal.DistanceRequest(), result), 0.0)
        return out


def _area(polygon: np.ndarray) -> float:
    """Area (m^2) of a counter-clockwise polygon ``(H, 2)`` (0 for fewer than 3 corners)."""
    if len(polygon) < 3:
        return 0.0
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _is_corner_of(poly: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """``(N, K)`` bool: which corners of the pieces ``poly`` (N, K, 3) are vertices of their triangles ``tri`` (N, 3, 3)."""
    return np.min(np.linalg.norm(poly[:, :, None, :] - tri[:, None, :, :], axis=3), axis=2) <= 1e-12


def _corners_behind(tri: np.ndarray, base: np.ndarray, base_normal: np.ndarray, margin: float) -> np.ndarray:
    """The distinct corners ``(P, 3)`` of triangles ``tri`` (N, 3, 3) that lie more than ``margin`` behind the
    plane of ``base`` (N, 3, 3) (unit normals ``base_normal`` (N, 3)) and inside the prism over it."""
    corners = tri.reshape(-1, 3)
    pair = np.repeat(np.arange(len(tri)), 3)
    b, n = base[pair], base_normal[pair]
    behind = np.einsum("nj,nj->n", corners - b[:, 0], n) < -margin
    for i in range(3):
        inward = _cross(n, b[:, (i + 1) % 3] - b[:, i])
        behind &= np.einsum("nj,nj->n", corners - b[:, i], inward) >= -_PRISM_SLACK * np.linalg.norm(inward, axis=1)
    return np.unique(corners[behind], axis=0)


class _Pieces(NamedTuple):
    """Clipped pieces of one fixture's triangle pairs: ``poly`` (N, 6, 3) with ``count`` (N,) corners and their
    signed gaps ``s`` (N, 6), ``vertex`` (N, 6) where a corner is a vertex of its triangle; ``push`` (N, 3) the force direction on the object; ``fixture`` index, fixture
    triangle ``face`` (N,), smallest ``gap``."""

    poly: np.ndarray
    count: np.ndarray
    s: np.ndarray
    vertex: np.ndarray
    push: np.ndarray
    fixture: int
    face: np.ndarray
    gap: float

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
from ..part import coal_mesh
from .pieces import (ROUND_OFF, Pieces, corners_behind, crease_edges, is_corner_of, on_walls, pieces_over,
                     triangle_normals, vertex_faces)
from .rest import Contact, Rest, rest_verdict
from .support import hull_indices_2d, plane_basis

_CROSSING_TOUCH = 1e-6  # m: an edge crossing counts in the touching set this close to the smallest gap
_FACING = 0.05         # triangles face each other when their normals' dot product is below -_FACING (3 deg off edge-on)
_MAX_PAIRS = 1 << 20  # triangle pairs one coal query may report
_HULL_CORNERS = 16      # at most this many contacts per direction bucket: the hull's extreme corners
_DIRECTION_BUCKET = 0.2  # contact directions in one bucket of this size (~11 deg) share one hull (reduce_contacts)


class Surface(NamedTuple):
    """A fixture's surface: ``name``, ``vertices`` (V, 3) m in the query frame, ``faces`` (F, 3) counter-clockwise."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray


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
        self._crease = [crease_edges(s.vertices, f, n) for s, f, n in zip(surfaces, self._faces, self._normal)]
        self._box = np.array([[np.min(s.vertices, axis=0), np.max(s.vertices, axis=0)] for s in surfaces]).reshape(-1, 2, 3)
        self._vertices = np.asarray(object_vertices, dtype=float)
        self._object_tri = self._vertices[np.asarray(object_faces)]
        self._object_normal = triangle_normals(self._object_tri)
        self._object_bvh = coal_mesh(object_vertices, object_faces)
        self._object_faces = np.asarray(object_faces)
        self._object_vertex_faces = vertex_faces(object_faces, len(object_vertices))
        self._object_crease = crease_edges(self._vertices, self._object_faces, self._object_normal)

    def contact(self, T_frame_object: np.ndarray, params: ContactParams = ContactParams(),
                exact_depth: bool = True) -> Contact:
        """Where the object at ``T_frame_object`` (4, 4) touches the fixtures, and its gap (see :class:`Contact`).

        An object deeper in a fixture than the sink allowance has no touching set; its depth is exact
        (coal's distance from each of its vertices inside the fixture to the fixture's surface) with
        ``exact_depth``, else a lower bound (more than the allowance), which is all a search needs.
        """
        fixture_gap, pieces, tf = self._gaps(T_frame_object, params, exact_depth)
        if np.any(fixture_gap < -params.sink_allowance - ROUND_OFF):
            empty = np.zeros((0, 3))
            return Contact(float(fixture_gap.min()), fixture_gap, empty, empty, np.zeros(0, np.int64),
                           np.zeros(0, np.int64))
        if not pieces:
            gap = self._distances(tf)
            fixture_gap = np.minimum(fixture_gap, gap)
            empty = np.zeros((0, 3))
            return Contact(float(fixture_gap.min(initial=np.inf)), fixture_gap, empty, empty,
                           np.zeros(0, np.int64), np.zeros(0, np.int64))
        return _touching_set(pieces, float(fixture_gap.min()), fixture_gap, params)

    def sinks(self, T_frame_object: np.ndarray, depth: float, params: ContactParams = ContactParams()) -> bool:
        """Whether the object at ``T_frame_object`` (4, 4) sinks deeper than ``depth`` (m, at least 0) into a fixture:
        ``contact(T_frame_object, params, exact_depth=False).gap < -depth``, without what only the touching set
        needs (the corners' push directions, the set, and the distances of an object clear of every fixture, whose
        gap is at least 0 then). The motion checks' question near a rest, asked at every sample there."""
        if not depth >= 0.0:
            raise ValueError(f"sinks: depth must be at least 0, got {depth!r}")
        fixture_gap, _, _ = self._gaps(T_frame_object, params, exact_depth=False, pushes=False)
        return bool(fixture_gap.min(initial=np.inf) < -depth)

    def _gaps(self, T_frame_object: np.ndarray, params: ContactParams, exact_depth: bool,
              pushes: bool = True) -> tuple[np.ndarray, list[Pieces], coal.Transform3s]:
        """Steps 1-4 of the module doc at ``T_frame_object``: the signed gap (m) to each fixture (K,) (``inf``: clear
        of it), the facing pieces (``pushes``: with their push directions) and the object's coal transform."""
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
            piece, fixture_gap[k] = self._fixture_gap(k, tf, R, t, placed, margins, params, exact_depth, pushes)
            if piece is not None:
                pieces.append(piece)
        return fixture_gap, pieces, tf

    def _fixture_gap(self, k: int, tf: coal.Transform3s, R: np.ndarray, t: np.ndarray, placed: np.ndarray,
                     margins: tuple[float, float], params: ContactParams,
                     exact_depth: bool, pushes: bool = True) -> tuple[Pieces | None, float]:
        """The facing pieces of the object (its vertices ``placed`` (V, 3) at ``R``, ``t``) over fixture ``k``
        (None when there are none or the object sinks deeper than the margins reach; ``pushes``: with their push
        directions), and its signed gap (m) to fixture ``k`` (``inf``: clear of it). See :meth:`contact`."""
        for margin in margins:
            piece, overlaps, crossing = self._pieces(k, tf, R, t, margin,
                                                     np.inf if exact_depth else params.sink_allowance + ROUND_OFF,
                                                     pushes)
            # Exact once the margin holds the deepest facing piece and it explains how deep crossing faces
            # reach; clear (or touching edge to edge) when nothing faces the object within the margin and
            # coal finds no overlap. Otherwise a larger margin finds the faces the object sinks behind.
            exact = ((piece is not None and piece.gap > -margin and crossing <= max(-piece.gap, 0.0) + params.band)
                     or (piece is None and not overlaps))
            if exact:
                return piece, (piece.gap if piece is not None else np.inf)
            if not exact_depth and (crossing > params.sink_allowance + ROUND_OFF or
                                    (piece is not None and piece.gap < -params.sink_allowance - ROUND_OFF)):
                break            # deeper than the allowance already: a search needs no more
        # deeper than the allowance: how deep?
        depth = max(crossing, margin, -piece.gap if piece is not None else 0.0)
        if exact_depth:   # (at least the margin: the object overlaps the fixture beyond it)
            inside = placed[np.all((placed >= self._box[k, 0]) & (placed <= self._box[k, 1]), axis=1)]
            depth = max(crossing, margin, self._inside_depth(inside, self._bvh[k], coal.Transform3s(), self._tri[k],
                                                             self._normal[k], self._vertex_faces[k], self._faces[k]))
        return None, -depth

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
        return rest_verdict(contact, self.names, T_frame_object, com_object, mass, params, must_rest,
                            np.asarray(gravity, dtype=float), exact_depth, forces)


    def _pieces(self, k: int, tf: coal.Transform3s, R: np.ndarray, t: np.ndarray, margin: float,
                depth_limit: float = np.inf, pushes: bool = True) -> tuple[Pieces | None, bool, float]:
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
            deep = corners_behind(object_tri[facing], fixture_tri[facing], fixture_normal[facing], depth_limit)
            if len(deep):
                return None, True, 2.0 * depth_limit
        creases = (self._crease[k][b[facing]], self._object_crease[a[facing]])
        piece = self._facing_pieces(k, object_tri[facing], object_normal[facing], fixture_tri[facing],
                                    fixture_normal[facing], b[facing], creases, pushes) if np.any(facing) else None
        crossing = meets & ~facing
        depth = 0.0
        if np.any(crossing) and (piece is None or piece.gap > -margin):
            # corners of a crossing face behind the other face, over it: how deep inside?
            behind_object = corners_behind(object_tri[crossing], fixture_tri[crossing], fixture_normal[crossing], margin)
            depth = self._inside_depth(behind_object, self._bvh[k], coal.Transform3s(), self._tri[k],
                                       self._normal[k], self._vertex_faces[k], self._faces[k], depth_limit)
            if depth <= depth_limit:
                behind_fixture = corners_behind(fixture_tri[crossing], object_tri[crossing], object_normal[crossing],
                                                 margin)
                depth = max(depth, self._inside_depth(behind_fixture, self._object_bvh, tf, self._object_tri @ R.T + t,
                                                      self._object_normal @ R.T, self._object_vertex_faces,
                                                      self._object_faces, depth_limit))
        return piece, bool(meets.any()), depth

    @staticmethod
    def _facing_pieces(k: int, object_tri: np.ndarray, object_normal: np.ndarray, fixture_tri: np.ndarray,
                       fixture_normal: np.ndarray, b: np.ndarray, creases: tuple[np.ndarray, np.ndarray],
                       pushes: bool = True) -> Pieces | None:
        """The pieces of facing triangle pairs (world triangles and unit normals, fixture face indices ``b``;
        ``creases`` (N, 3) bool each: which edges of the fixture's and of the object's triangles are creases); not
        ``pushes``: without their push directions (``push`` None)."""
        # the object's faces over the fixture's (pushed along the fixture's normal), and the fixture's
        # faces under the object's (a rim, an edge: pushed against the object face's normal), in one batch
        n = len(object_tri)
        tri, base = np.concatenate([object_tri, fixture_tri]), np.concatenate([fixture_tri, object_tri])
        base_normal = np.concatenate([fixture_normal, object_normal])
        poly, count, s = pieces_over(tri, base, base_normal)
        valid = np.arange(poly.shape[1])[None, :] < count[:, None]
        if not valid.any():
            return None
        keep = count > 0
        # the gap: from the object's corners over the fixture's faces (exact distances to the surface under
        # them); the fixture's corners under the object's faces only where none lies over a fixture face
        # (a knife edge, a rim's corner), as inside the object they measure to one face, maybe not the nearest
        up = (np.arange(len(poly)) < n)[:, None] & valid
        gap = float(np.min(s[up] if np.any(up) else s[valid]))
        push = _pushes(poly, tri, base, base_normal, n, np.concatenate(creases), np.concatenate(creases[::-1]))[keep] \
            if pushes else None
        return Pieces(poly[keep], count[keep], s[keep], is_corner_of(poly, tri)[keep], push, k,
                      np.concatenate([b, b])[keep], gap)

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


def _pushes(poly: np.ndarray, tri: np.ndarray, base: np.ndarray, base_normal: np.ndarray, n: int,
            base_crease: np.ndarray, tri_crease: np.ndarray) -> np.ndarray:
    """``(N, K, 3)`` the unit direction a fixture pushes the object along at each corner of the pieces ``poly``
    (N, K, 3) of ``tri`` over ``base`` (N, 3, 3) (the first ``n`` rows an object face over a fixture face, the rest
    a fixture face under an object face; ``*_crease`` (N, 3) which of each triangle's edges are creases).

    A corner on no crease of the fixture (a face on a face, an object edge or vertex on a fixture face) is pushed
    along the fixture face's normal; one on a fixture crease (a rim, an edge) but on no object crease along the
    object face's normal (a rim pushes along the face it touches, not along its own faces'); one on creases of
    both (an edge across an edge) perpendicular to both edges."""
    tri_normal = triangle_normals(tri)
    first = (np.arange(len(poly)) < n)[:, None, None]
    on_base = on_walls(poly, base, base_normal) & base_crease[:, None, :]
    on_tri = on_walls(poly, tri, tri_normal) & tri_crease[:, None, :]
    on_fixture, on_object = np.where(first, on_base, on_tri), np.where(first, on_tri, on_base)
    fixture_normal = np.where(first[:, 0], base_normal, tri_normal)[:, None, :]
    object_normal = np.where(first[:, 0], tri_normal, base_normal)[:, None, :]
    push = np.where(on_fixture.any(axis=2)[..., None], -object_normal, fixture_normal)
    both = on_fixture.any(axis=2) & on_object.any(axis=2)
    if np.any(both):
        rows, slots = np.nonzero(both)
        fixture_tri, object_tri = np.where(first[:, 0, :, None], base, tri), np.where(first[:, 0, :, None], tri, base)
        edge_f = _edge_direction(fixture_tri[rows], np.argmax(on_fixture[rows, slots], axis=1))
        edge_o = _edge_direction(object_tri[rows], np.argmax(on_object[rows, slots], axis=1))
        across = np.cross(edge_f, edge_o)
        outward = fixture_normal[rows, 0] - object_normal[rows, 0]
        across *= np.sign(np.einsum("nj,nj->n", across, outward))[:, None]
        size = np.linalg.norm(across, axis=1)
        parallel = size < 1e-6   # edge along edge: between the two faces' directions
        across[parallel] = outward[parallel]
        push[rows, slots] = across / np.linalg.norm(across, axis=1, keepdims=True)
    return push


def _edge_direction(triangles: np.ndarray, edge: np.ndarray) -> np.ndarray:
    """``(P, 3)`` unit direction of edge ``edge`` (P,) (vertex ``i`` to ``i + 1``) of each triangle (P, 3, 3)."""
    rows = np.arange(len(triangles))
    d = triangles[rows, (edge + 1) % 3] - triangles[rows, edge]
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)


def _touching_set(pieces: list[Pieces], gap: float, fixture_gap: np.ndarray, params: ContactParams) -> Contact:
    """The :class:`Contact` of the facing ``pieces`` (the object's smallest ``gap``, its ``fixture_gap`` (K,)):
    the pieces' corners within ``params.band`` of the gap, reduced to those equilibrium needs."""
    points, normals, fixture, face = [], [], [], []
    for piece in pieces:
        # the corners (object and fixture vertices over the other's faces, edge crossings) within the band
        # (a corner cut by the other's edges counts only where it touches: an edge crossing a table's
        # diagonal a little above it is no support)
        near = np.where(piece.vertex, piece.s <= gap + params.band + ROUND_OFF, piece.s <= gap + _CROSSING_TOUCH)
        rows, slots = np.nonzero((np.arange(piece.poly.shape[1])[None, :] < piece.count[:, None]) & near)
        points.append(piece.poly[rows, slots])
        normals.append(piece.push[rows, slots])
        fixture.append(np.full(len(rows), piece.fixture))
        face.append(piece.face[rows])
    points, normals, fixture, face = reduce_contacts(np.vstack(points), np.vstack(normals),
                                                     np.concatenate(fixture), np.concatenate(face))
    return Contact(gap, fixture_gap, points, normals, fixture, face)

"""The online object placement planner: stable rests of an object on an environment near a point.

:func:`plan_place` follows Harada's Sec. II (see docs/placement.md): Contacting
environment clusters near the point, paired with the object's support patches; the
Convexity Test prunes pairs; each surviving pair is aligned plane to plane, turned
about the normal and placed around the point, optionally slid against a second
cluster; candidates are taken nearest first through the Contact Test and the Stability
Test of the one contact model (:meth:`dualarm_cli.geometry.contact.Fixtures.judge`:
signed gaps from coal, sinking at most the allowance, the touching set within a narrow
band, the friction-cone equilibrium LP on it) until ``top`` distinct placements are found.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from ..contract.contact import check_contact
from ..contract.placement import Placement
from ..db.hdf5 import Database
from ..errors import InputError, NoSolution
from ..geometry.contact import Fixtures, Surface
from ..geometry.rest import touches
from ..params import PlaceParams
from ..poses import transform_points
from . import checks


class PlaceCounts(NamedTuple):
    """What each stage of the search kept and dropped.

    ``env_clusters``: Contacting environment clusters within the radius; ``pairs``:
    (object patch, supporting environment cluster) pairs; ``convexity_pruned``: pairs
    the Convexity Test dropped; ``candidates``: poses generated from the others;
    ``duplicates``: candidates equal (within tolerance) to one already accepted;
    ``no_contact`` and ``penetration``: rejected by the Contact Test (not touching the
    support cluster, or sinking into the environment deeper than the sink allowance);
    ``unstable``: rejected by the Stability Test;
    ``accepted``; ``unevaluated``: left once ``top`` placements were found.
    """

    env_clusters: int
    pairs: int
    convexity_pruned: int
    candidates: int
    duplicates: int
    no_contact: int
    penetration: int
    unstable: int
    accepted: int
    unevaluated: int


class PlaceResult(NamedTuple):
    """``placements`` best (nearest) first, and the search's ``counts``; ``complete``: False when the time limit
    stopped the search before ``top`` placements were found or every candidate was judged."""

    placements: tuple
    counts: PlaceCounts
    complete: bool = True


def plan_place(object_db: Database, env_db: Database, T_world_env: np.ndarray, point_env: np.ndarray,
               top: int = 5, radius: float = 0.1, params: PlaceParams = PlaceParams(),
               seed: int = 0, time_limit: float | None = None) -> PlaceResult:
    """Up to ``top`` stable placements of the object on the environment near ``point_env``.

    ``point_env`` (3,) is in the environment mesh's frame and ``T_world_env`` places the
    environment in the world (gravity is world -z). ``radius`` (m) bounds the distance
    from the point to the environment clusters used. ``seed`` turns the ring of
    positions sampled around the point. Raises :class:`NoSolution` when no Contacting
    cluster is near the point or nothing rests stably there. ``time_limit`` (s, None: none):
    the candidates are judged until it has passed (counted from the call); the placements
    accepted by then are the answer (``complete`` False), or NoSolution naming the stage.

    The stages: the environment's supports near the point (:func:`_environment_near`), the
    candidates of every (object patch, support) pair the Convexity Test lets through, in
    the order they are judged (:func:`_candidates`), then the Contact and Stability Tests
    nearest first until ``top`` are accepted (:func:`_accept`).
    """
    _check_query(object_db, top, radius, params)
    deadline = None if time_limit is None else time.perf_counter() + float(time_limit)
    point_env = np.asarray(point_env, dtype=float)
    gravity_env = T_world_env[:3, :3].T @ np.array([0.0, 0.0, -1.0])
    com = np.asarray(object_db.mesh.com, dtype=float)
    vertices = np.asarray(object_db.mesh.vertices, dtype=float)
    body_radius = float(np.max(np.linalg.norm(vertices - com, axis=1)))
    hull = object_db.mesh.hull
    hull_vertices = np.asarray(hull.vertices)
    near, nearby, supports = _environment_near(env_db.clusters, point_env, radius, radius + 2.0 * body_radius,
                                               gravity_env, params)
    object_supports = checks.object_supports(hull, object_db.clusters, params)
    candidates = _candidates(supports, nearby, object_supports, hull_vertices, com, point_env, radius, params, seed,
                             gravity_env)
    fixtures = Fixtures([Surface("environment", env_db.mesh.vertices, env_db.mesh.faces)], vertices,
                        object_db.mesh.faces)
    judge = _Judge(fixtures, com, object_db.mesh.mass, gravity_env, np.asarray(env_db.clusters.face_cluster),
                   params)
    accepted, tally, evaluated = _accept(candidates, judge, hull_vertices, T_world_env, top, deadline)
    cut = len(accepted) < top and evaluated < len(candidates.order)
    pairs, pruned, count = len(candidates.pairs), candidates.pruned, len(candidates.poses)
    counts = PlaceCounts(env_clusters=near, pairs=pairs, convexity_pruned=pruned, candidates=count,
                         accepted=len(accepted), unevaluated=count - evaluated, **tally)
    if not accepted and cut:
        raise NoSolution(f"stage contact and stability tests: the time limit ({time_limit:g} s) ran out after "
                         f"judging {evaluated} of {count} candidate poses ({pairs} cluster pairs), none stable yet: "
                         f"{tally['no_contact']} not touching, {tally['penetration']} sinking in, "
                         f"{tally['unstable']} unstable")
    if not accepted:
        raise NoSolution(f"no stable placement within --radius {radius:g} m of the point {point_env.tolist()}: "
                         f"{pairs} cluster pairs ({pruned} pruned by the Convexity Test), {count} "
                         f"poses: {tally['no_contact']} not touching, {tally['penetration']} sinking in deeper than "
                         f"{params.contact.sink_allowance * 1000:g} mm, "
                         f"{tally['unstable']} unstable")
    return PlaceResult(tuple(accepted), counts, not cut)


def _check_query(object_db: Database, top: int, radius: float, params: PlaceParams) -> None:
    """InputError for a bad ``--top``, ``--radius``, contact setting, or an object without a positive mass."""
    if top < 1:
        raise InputError(f"--top {top}: must be at least 1")
    if not np.isfinite(radius) or radius <= 0:
        raise InputError(f"--radius {radius}: must be a positive number of metres")
    check_contact(params.contact, "plan-place (--friction, --sink-allowance, --band)")
    if not object_db.mesh.mass > 0:
        raise InputError("--object-db: the object's mass is not positive; rebuild it with `dualarm build-db --mass KG`")


def _environment_near(env_clusters, point_env: np.ndarray, radius: float, reach: float, gravity_env: np.ndarray,
                      params: PlaceParams) -> tuple[int, list[checks.Patch], list[checks.Patch]]:
    """The environment near ``point_env`` (3,): how many Contacting clusters lie within ``radius`` m, their patches
    (the second contacts) and those of them facing up within ``max_support_tilt`` of -``gravity_env`` (the
    supports). ``reach`` (m): the radius plus the object's size, the clusters worth looking at.
    :class:`NoSolution` when there is no Contacting cluster, none near the point, or no support."""
    if not np.any(env_clusters.contacting):
        raise NoSolution("the environment database has no Contacting cluster to place on")
    env_patches = checks.cluster_patches(env_clusters, _clusters_within(env_clusters, point_env, reach))
    cluster_distance = np.array([checks.patch_distance(p, point_env) for p in env_patches])
    contacting = np.array([bool(env_clusters.contacting[p.cluster]) for p in env_patches], dtype=bool)
    near = contacting & (cluster_distance <= radius)
    if not np.any(near):
        everywhere = checks.cluster_patches(env_clusters, np.flatnonzero(env_clusters.contacting))
        nearest = min(checks.patch_distance(p, point_env) for p in everywhere)
        raise NoSolution(f"no Contacting cluster of the environment within --radius {radius:g} m of the point "
                         f"{point_env.tolist()} (the nearest is {nearest:.3f} m away); move the point onto a "
                         "surface or raise --radius")
    nearby = [p for p, ok in zip(env_patches, near) if ok]    # Contacting, within the radius
    supports = [p for p in nearby if -(p.normal @ gravity_env) >= np.cos(params.max_support_tilt)]
    if not supports:
        raise NoSolution(f"the environment clusters within {radius:g} m of the point are all steeper than "
                         f"{np.degrees(params.max_support_tilt):.0f} degrees; nothing can rest there")
    return int(np.count_nonzero(near)), nearby, supports


class _Candidates(NamedTuple):
    """The candidate poses of the placement search, in the environment's frame.

    ``poses`` (N, 4, 4) ``T_env_object``; ``distances`` (N,) m from the point to where the
    centre of mass projects onto the support plane; ``pair_of`` (N,) the index in ``pairs``
    ((object patch, environment support) of every pair tried, the pruned ones included);
    ``away`` (N, 3): the directions off the planes each was put against; ``pruned``: pairs
    the Convexity Test dropped; ``order`` (N,): the order they are judged in; ``bound`` (N,) m: an upper bound on
    each one's stability margin (inf: none known), so a tie at the ``--top`` cut skips those that cannot rank in it.
    """

    poses: np.ndarray
    distances: np.ndarray
    pair_of: np.ndarray
    away: np.ndarray
    pairs: list
    pruned: int
    order: np.ndarray
    bound: np.ndarray


def _candidates(supports: list[checks.Patch], nearby: list[checks.Patch], object_supports: list[checks.Patch],
                hull_vertices: np.ndarray, com: np.ndarray, point_env: np.ndarray, radius: float,
                params: PlaceParams, seed: int, gravity_env: np.ndarray) -> _Candidates:
    """The poses of every (object patch, support) pair the Convexity Test lets through: aligned, turned about the
    normal, placed around the point, and slid against the second contacts (``nearby``, within ``radius`` m)."""
    poses, distances, pair_of, pairs, pruned, away = [], [], [], [], 0, []
    phase = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi)
    angles = 2.0 * np.pi * np.arange(params.rotations) / params.rotations
    for env_patch in supports:
        positions = _positions(env_patch, point_env, params, phase)
        seconds = [w for w in nearby if w.cluster != env_patch.cluster
                   and abs(w.normal @ env_patch.normal) < np.cos(params.parallel_angle)]
        for object_patch in object_supports:
            pairs.append((object_patch, env_patch))
            if not checks.convexity_test(object_patch, env_patch):
                pruned += 1
                continue
            aligned = checks.aligned_poses(object_patch, env_patch, angles, positions, com)
            slid, second = checks.second_contact_slides(aligned, hull_vertices, com, env_patch, seconds, radius)
            both = np.concatenate([aligned, slid])
            away.append(env_patch.normal + np.concatenate([np.zeros((len(aligned), 3)), second]))
            c = both[:, :3, :3] @ com + both[:, :3, 3]
            foot = c - np.outer(c @ env_patch.normal - env_patch.offset, env_patch.normal)
            poses.append(both)
            distances.append(np.linalg.norm(foot - point_env, axis=1))
            pair_of.append(np.full(len(both), len(pairs) - 1))
    poses = np.concatenate(poses) if poses else np.zeros((0, 4, 4))
    distances = np.concatenate(distances) if distances else np.zeros(0)
    pair_of = np.concatenate(pair_of) if pair_of else np.zeros(0, dtype=int)
    away = np.concatenate(away) if away else np.zeros((0, 3))
    # nearest first; among candidates equally near, the pairs the object stands on stably on a level
    # plane first (a curved part has thousands of hull facets, most of them on its sides)
    standing = np.array([checks.standing_margin(object_patch, com) for object_patch, _ in pairs], dtype=float)
    order = np.lexsort((np.arange(len(distances)), -standing[pair_of], np.round(distances, 9)))
    # a bound on the stability margin of a candidate on a level support with no second contact: the margin of
    # the centre of mass in its patch's convex hull (its contacts lie in the patch); none (inf) otherwise
    level = np.array([env_patch.normal @ -gravity_env > 1.0 - 1e-9 for _, env_patch in pairs], dtype=bool)
    bound = np.array([checks.hull_margin(object_patch, com) if level[k] else np.inf
                      for k, (object_patch, _) in enumerate(pairs)], dtype=float)
    alone = np.all(np.abs(away - np.array([pairs[k][1].normal for k in pair_of]).reshape(-1, 3)) < 1e-12, axis=1)
    bound = np.where(alone, bound[pair_of] if len(pair_of) else np.zeros(0), np.inf)
    return _Candidates(poses, distances, pair_of, away, pairs, pruned, order, bound)


class _Judge(NamedTuple):
    """The Contact and Stability Tests of one placement query (environment frame): the one contact model
    ``fixtures``, the object's centre of mass ``com`` (3,) and ``mass`` (kg), ``gravity_env`` (3,), the
    environment's ``face_cluster`` (F,) and the parameters."""

    fixtures: Fixtures
    com: np.ndarray
    mass: float
    gravity_env: np.ndarray
    face_cluster: np.ndarray
    params: PlaceParams

    def __call__(self, T: np.ndarray, away: np.ndarray, env_patch: checks.Patch):
        """``(failure, T, rest)`` of the candidate ``T`` (4, 4) ``T_env_object`` put against planes whose directions
        off them sum to ``away`` (3,): ``failure`` the tally it counts in (``penetration``, ``no_contact``,
        ``unstable``) or None when it rests, ``T`` lifted out of a slight sinking, ``rest`` the contact model's
        verdict (None when the candidate overlaps the environment)."""
        contact_params = self.params.contact
        if self.fixtures.overlaps(T, away * (contact_params.sink_allowance + 2.0 * contact_params.band)):
            return "penetration", T, None   # still overlapping when moved off the planes it was put against
        rest = self.fixtures.judge(T, self.com, self.mass, contact_params, gravity=self.gravity_env,
                                   exact_depth=False)
        if -contact_params.sink_allowance <= rest.contact.gap < 0.0:
            # a support patch that is not quite flat (a hull facet of a curved part) sinks in a little: the
            # touching set is judged as if lifted out, and the placement printed is the lifted one
            T = T.copy()
            T[:3, 3] -= rest.contact.gap * env_patch.normal
            rest = self.fixtures.judge(T, self.com, self.mass, contact_params, gravity=self.gravity_env,
                                       exact_depth=False)
        contact = rest.contact
        if contact.gap < -contact_params.sink_allowance:
            return "penetration", T, rest
        if not touches(contact, contact_params) or not np.any(self.face_cluster[contact.face] == env_patch.cluster):
            return "no_contact", T, rest
        if not rest.ok or rest.equilibrium.robustness < self.params.min_robustness - 1e-9:
            return "unstable", T, rest
        return None, T, rest


def _accept(candidates: _Candidates, judge: _Judge, hull_vertices: np.ndarray, T_world_env: np.ndarray,
            top: int, deadline: float | None = None) -> tuple[list[Placement], dict[str, int], int]:
    """The candidates judged in order until ``top`` are accepted (or ``deadline``, ``time.perf_counter()`` s, has
    passed), duplicates skipped: the placements (world frame), the tally of the rejected by reason, and how many
    were evaluated."""
    accepted: list[Placement] = []
    accepted_hulls: list[np.ndarray] = []
    tally = dict(duplicates=0, no_contact=0, penetration=0, unstable=0)
    evaluated = 0
    params = judge.params
    for i in candidates.order:
        if deadline is not None and time.perf_counter() > deadline:
            break
        if len(accepted) >= top:
            cut = _rank_distance(accepted[-1].distance)
            if _rank_distance(candidates.distances[i]) > cut:
                break   # the last tie at the cut is judged whole: ties are ranked below, not by the order judged
            if candidates.bound[i] < _tie_threshold(accepted, cut, top) - 1e-6:
                continue   # its margin cannot reach the tie's places in the top: not judged (unevaluated)
        evaluated += 1
        object_patch, env_patch = candidates.pairs[candidates.pair_of[i]]
        placed_hull = transform_points(candidates.poses[i], hull_vertices)
        if _has_duplicate(placed_hull, accepted_hulls, params.duplicate_distance, params.merge_symmetric):
            tally["duplicates"] += 1
            continue
        failure, T, rest = judge(candidates.poses[i], candidates.away[i], env_patch)
        if failure is not None:
            tally[failure] += 1
            continue
        accepted_hulls.append(placed_hull)
        accepted.append(Placement(T_world_env @ T, float(candidates.distances[i]), object_patch.cluster,
                                  env_patch.cluster, transform_points(T_world_env, rest.contact.points),
                                  rest.margin, rest.equilibrium.robustness))
    return sorted(accepted, key=lambda placement: _rank(placement, judge.com))[:top], tally, evaluated


def _tie_threshold(accepted: list[Placement], cut: float, top: int) -> float:
    """The stability margin a candidate of the tie at distance ``cut`` must reach to rank among the ``top``."""
    tie = sorted((p.stability_margin for p in accepted if _rank_distance(p.distance) == cut), reverse=True)
    slots = top - (len(accepted) - len(tie))
    return tie[slots - 1] if 0 < slots <= len(tie) else -np.inf


def _rank_distance(distance: float) -> float:
    """The distance (m) placements are ranked by: to the micrometre printed, so that equal ones tie."""
    return round(float(distance), 6)


def _rank(placement: Placement, com_object: np.ndarray) -> tuple[float, float, float]:
    """Nearest first; ties by the stability margin (the larger first: the centre of mass farthest inside the
    support), then by the height (world z) of the centre of mass ``com_object`` (3,) (the lower first)."""
    T = placement.T_world_object
    return (_rank_distance(placement.distance), -round(float(placement.stability_margin), 6),
            round(float(T[2, :3] @ com_object + T[2, 3]), 6))


def _clusters_within(clusters, point: np.ndarray, reach: float) -> np.ndarray:
    """Ids of the clusters that may come within ``reach`` (m) of ``point``: a cheap superset, from each
    cluster's plane distance and the sphere about its centroid that holds its boundary."""
    plane = np.abs(clusters.normal @ point - clusters.offset) <= reach
    loop_cluster = clusters.boundary_loop_cluster
    point_cluster = np.repeat(loop_cluster, np.diff(clusters.boundary_loop_start))
    spread = np.linalg.norm(clusters.boundary_points - clusters.centroid[point_cluster], axis=1)
    radius = np.zeros(clusters.count)
    np.maximum.at(radius, point_cluster, spread)
    sphere = np.linalg.norm(clusters.centroid - point, axis=1) - radius <= reach
    return np.flatnonzero(plane & sphere)


def _positions(env_patch: checks.Patch, point_env: np.ndarray, params: PlaceParams, phase: float) -> np.ndarray:
    """The point's projection onto the patch's plane and a ring of ``positions - 1`` around it, ``(positions, 3)``."""
    n = env_patch.normal
    foot = point_env - n * (n @ point_env - env_patch.offset)
    ring = max(params.positions - 1, 0)
    d, e = env_patch.R_body_patch[:, 0], env_patch.R_body_patch[:, 1]
    angles = phase + 2.0 * np.pi * np.arange(ring) / max(ring, 1)
    return np.array([foot] + [foot + params.position_spread * (np.cos(a) * d + np.sin(a) * e) for a in angles])


def _has_duplicate(placed_hull: np.ndarray, accepted_hulls: list[np.ndarray], tolerance: float,
                   merge_symmetric: bool) -> bool:
    """Is the object, its hull vertices placed at ``placed_hull`` (H, 3), where an accepted placement
    (each (H, 3)) put it, to within ``tolerance`` m?

    Without ``merge_symmetric``, vertex by vertex: the same pose. With it, as sets: the part
    fills the same space, so poses that differ by a symmetry of the part (a bar turned end
    for end, a peg about its axis) are one placement.
    """
    from scipy.spatial import cKDTree  # imported here (start-up)

    for other in accepted_hulls:
        if not merge_symmetric:
            if np.linalg.norm(placed_hull - other, axis=1).max() <= tolerance:
                return True
            continue
        # sets within the tolerance of each other have bounding boxes within it too
        if (np.abs(placed_hull.min(axis=0) - other.min(axis=0)).max() > tolerance
                or np.abs(placed_hull.max(axis=0) - other.max(axis=0)).max() > tolerance):
            continue
        if (np.isfinite(cKDTree(other).query(placed_hull, distance_upper_bound=tolerance)[0]).all()
                and np.isfinite(cKDTree(placed_hull).query(other, distance_upper_bound=tolerance)[0]).all()):
            return True
    return False

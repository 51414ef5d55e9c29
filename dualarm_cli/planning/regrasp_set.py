"""The regrasp set DP, offline: handover poses, rest poses, and what is reachable there.

See docs/regrasp_set.md. Poses are ``T_world_object`` (world = the robot's base frame) or
``T_plane_object`` (a horizontal plane at z = 0); metres and radians.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from ..db.regrasp import Reachability, RegraspSet, pack_bits
from ..geometry.support import support_margin
from ..grasping.candidates import GraspSet
from ..grasping.hand import HandModel
from ..io.robotfile import SIDES
from ..params import GraspParams, IKParams, RegraspParams
from ..part import Part

if TYPE_CHECKING:
    from ..robot.model import Robot

Progress = Callable[[str, int, int], None]
_POSES_PER_BLOCK = 16   # handover poses per IK call: fixes the IK seeds, whatever the number of workers


def handover_poses(params: RegraspParams = RegraspParams()) -> np.ndarray:
    """``T_world_object`` ``(P * D * S, 4, 4)``: a grid of positions times object orientations.

    Positions: ``handover_grid`` points per axis over ``handover_center +- handover_half_extent``.
    Orientations: the object's z axis along each vertex of an icosphere (``D`` directions),
    times ``S = orientation_spins`` rotations about that direction.
    """
    axes = [np.linspace(c - h, c + h, n) if n > 1 else np.array([c])
            for c, h, n in zip(params.handover_center, params.handover_half_extent, params.handover_grid)]
    positions = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    R = orientations(params.orientation_subdivisions, params.orientation_spins)
    T = np.tile(np.eye(4), (len(positions) * len(R), 1, 1))
    T[:, :3, :3] = np.tile(R, (len(positions), 1, 1))
    T[:, :3, 3] = np.repeat(positions, len(R), axis=0)
    return T


def orientations(subdivisions: int, spins: int) -> np.ndarray:
    """Rotations ``(D * spins, 3, 3)``: object z along each icosphere vertex, spun about it."""
    directions = np.asarray(trimesh.creation.icosphere(subdivisions=subdivisions).vertices)
    out = []
    for d in directions:
        R_align = _align_z(d)
        for k in range(spins):
            out.append(Rotation.from_rotvec(d * 2 * np.pi * k / spins).as_matrix() @ R_align)
    return np.array(out)


def _align_z(d: np.ndarray) -> np.ndarray:
    """A rotation ``(3, 3)`` taking +z to the unit vector ``d`` (``trimesh.geometry.align_vectors``)."""
    return trimesh.geometry.align_vectors([0.0, 0.0, 1.0], d)[:3, :3]


def rest_poses(part: Part) -> tuple[np.ndarray, np.ndarray]:
    """Stable rests of ``part`` on a horizontal plane: ``T_plane_object`` ``(K, 4, 4)`` and margins ``(K,)`` m.

    A rest is a face of the part's convex hull (coplanar hull triangles merged) on which its
    centre of mass projects strictly inside; the margin is its distance
    to the nearest edge. The object touches z = 0 from above, the centre of mass above
    the origin. Sorted by margin, largest first.
    """
    hull, com = part.hull, part.com
    groups = [np.asarray(f) for f in hull.facets]
    grouped = np.zeros(len(hull.faces), bool)
    for g in groups:
        grouped[g] = True
    groups += [np.array([i]) for i in np.flatnonzero(~grouped)]
    poses, margins = [], []
    for g in groups:
        normal = hull.face_normals[g[0]]
        R = _align_z(-normal).T                                  # plane frame <- object: normal goes to -z
        points = hull.vertices[np.unique(hull.faces[g])] @ R.T
        c = R @ com
        margin = float(support_margin(points, c).margin)
        if margin <= 0:
            continue
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = [-c[0], -c[1], -points[:, 2].min()]
        poses.append(T)
        margins.append(margin)
    order = np.argsort(-np.asarray(margins), kind="stable")
    return np.asarray(poses).reshape(-1, 4, 4)[order], np.asarray(margins)[order]


def rest_clearance(hand: HandModel, grasps: GraspSet, T_plane_object: np.ndarray,
                   grasp_params: GraspParams) -> np.ndarray:
    """``(K, N)`` bool: grasp ``i``'s hand (opened by the clearance) stays in z >= 0 at rest ``k``."""
    out = np.ones((len(T_plane_object), grasps.count), bool)
    if grasps.count == 0:
        return out
    T_tool_shapes = hand.placements(grasps.width + 2 * grasp_params.clearance)   # (N, S, 4, 4)
    down = np.array([0.0, 0.0, -1.0])
    for k, T_po in enumerate(T_plane_object):
        T_plane_shapes = T_po @ grasps.T_object_tool[:, None] @ T_tool_shapes
        for s, shape in enumerate(hand.shapes):
            out[k] &= -shape.support(T_plane_shapes[:, s], down) >= 0.0
    return out


def hands_free_table(hands: dict[str, HandModel], grasps: dict[str, GraspSet],
                     grasp_params: GraspParams) -> np.ndarray:
    """``(N_r, N_l)`` bool: right grasp ``i`` and left grasp ``j`` leave the hands apart.

    Each hand shape is bounded by a box (exact for boxes, larger for cylinders and
    spheres), so a pair marked free is free; the test is the separating-axis test of
    every right box against every left box, in the object frame.
    """
    boxes = {}
    for side in SIDES:
        g, hand = grasps[side], hands[side]
        T = g.T_object_tool[:, None] @ hand.placements(g.width + 2 * grasp_params.clearance)   # (N, S, 4, 4)
        local = [s.obb() for s in hand.shapes]
        centre_local = np.array([c for c, _ in local])
        half = np.array([h for _, h in local])                                             # (S, 3)
        centre = np.einsum("nsij,sj->nsi", T[..., :3, :3], centre_local) + T[..., :3, 3]
        boxes[side] = (centre, T[..., :3, :3], half, np.linalg.norm(half, axis=1))
    c_r, R_r, h_r, r_r = boxes["right"]
    c_l, R_l, h_l, r_l = boxes["left"]
    free = np.ones((len(c_r), len(c_l)), bool)
    # shape pairs, largest first: a pair of grasps found colliding is not tested again
    order = sorted(((a, b) for a in range(len(h_r)) for b in range(len(h_l))), key=lambda ab: -(r_r[ab[0]] + r_l[ab[1]]))
    for a, b in order:
        i, j = np.nonzero(free)
        near = np.linalg.norm(c_r[i, a] - c_l[j, b], axis=1) <= r_r[a] + r_l[b]
        i, j = i[near], j[near]
        if len(i):
            hit = _boxes_overlap(c_r[i, a], R_r[i, a], np.broadcast_to(h_r[a], (len(i), 3)),
                                 c_l[j, b], R_l[j, b], np.broadcast_to(h_l[b], (len(i), 3)))
            free[i[hit], j[hit]] = False
    return free


def _boxes_overlap(c1, R1, h1, c2, R2, h2) -> np.ndarray:
    """``(K,)`` bool: oriented boxes overlap (centres ``(K, 3)``, axes as columns ``(K, 3, 3)``, half extents ``(K, 3)``).

    The separating-axis test over the 15 axes in the first box's frame (Gottschalk's
    form); a near-degenerate cross-product axis is padded by ``eps`` so that it never
    separates touching boxes wrongly.
    """
    eps = 1e-9
    R = np.einsum("kji,kjl->kil", R1, R2)                 # box 2's axes in box 1's frame
    t = np.einsum("kji,kj->ki", R1, c2 - c1)              # box 2's centre in box 1's frame
    A = np.abs(R) + eps
    sep = np.any(np.abs(t) > h1 + np.einsum("kij,kj->ki", A, h2), axis=1)
    sep |= np.any(np.abs(np.einsum("ki,kij->kj", t, R)) > np.einsum("ki,kij->kj", h1, A) + h2, axis=1)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            ra = h1[:, i1] * A[:, i2, j] + h1[:, i2] * A[:, i1, j]
            rb = h2[:, j1] * A[:, i, j2] + h2[:, j2] * A[:, i, j1]
            sep |= np.abs(t[:, i2] * R[:, i1, j] - t[:, i1] * R[:, i2, j]) > ra + rb
    return ~sep


def reachability(robot: Robot, side: str, grasps: GraspSet, T_world_object: np.ndarray,
                 object_mesh: tuple[np.ndarray, np.ndarray], grasp_params: GraspParams, workers: int,
                 seed: int, ik_params: IKParams,
                 progress: Progress | None = None) -> Reachability:
    """The grasps of the ``side`` hand with a collision-free IK solution at each handover pose.

    Collision-free: the robot (the other arm at home, this hand at the grasp's width plus
    the clearance) with itself per the SRDF and with the object, the fingers of this
    hand excepted. IK runs on ``workers`` processes; the result does not depend on it.
    """
    from ..robot.collision import CollisionChecker
    from ..robot.parallel import ParallelIK

    spec = robot.spec
    n_poses, n_grasps = len(T_world_object), grasps.count
    n_arm = len(spec.arms[side].joints)
    rows, cols, qs = [], [], []
    if n_grasps and n_poses:
        checker = CollisionChecker(robot, object_mesh=object_mesh, threads=max(1, workers))
        mask = moving_pairs(checker, side)
        width = grasps.width + 2 * grasp_params.clearance
        with ParallelIK(spec, workers) as ik:
            for block, start in enumerate(range(0, n_poses, _POSES_PER_BLOCK)):
                poses = np.arange(start, min(start + _POSES_PER_BLOCK, n_poses))
                T_world_tool = (T_world_object[poses, None] @ grasps.T_object_tool[None]).reshape(-1, 4, 4)
                block_seed = int(np.random.SeedSequence([seed, SIDES.index(side), block]).generate_state(1)[0])
                result = ik.solve(side, T_world_tool, ik_params, seed=block_seed)
                ok = np.flatnonzero(result.ok)
                pose_of, grasp_of = poses[ok // n_grasps], ok % n_grasps
                q = robot.configuration({side: result.q[ok]}, width={side: width[grasp_of]}, n=len(ok))
                clear = ~checker.collides_masked(q, mask, T_world_object[pose_of])
                rows.append(pose_of[clear])
                cols.append(grasp_of[clear])
                qs.append(result.q[ok[clear]])
                if progress:
                    progress(f"{side} hand reachability", int(poses[-1]) + 1, n_poses)
    pose_of = np.concatenate(rows) if rows else np.zeros(0, np.int64)
    grasp_of = np.concatenate(cols) if cols else np.zeros(0, np.int64)
    q = np.concatenate(qs) if qs else np.zeros((0, n_arm))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(pose_of, minlength=n_poses))]).astype(np.int64)
    return Reachability(indptr=indptr, grasp=grasp_of.astype(np.int64), q=q)


def moving_pairs(checker, side: str) -> np.ndarray:
    """The pair mask of ``checker.collides(q, T, holding=(side,))`` less the pairs this arm cannot change.

    With the other arm at home, a pair of two geometries that the ``side`` arm does not
    carry (and that is not the object) is the same in every configuration (a property
    of the home posture), so it is left out.
    """
    mask = checker.pair_mask(holding=(side,))
    gm, model = checker.geometry_model, checker.model
    arm = {model.getJointId(name) for name in checker.robot.spec.arms[side].joints}
    moves = np.array([bool(arm.intersection(model.supports[g.parentJoint])) or g.name == "object"
                      for g in gm.geometryObjects])
    pairs = np.array([[p.first, p.second] for p in gm.collisionPairs], dtype=np.int64).reshape(-1, 2)
    return mask & (moves[pairs[:, 0]] | moves[pairs[:, 1]])


def build_regrasp_set(robot: Robot, hands: dict[str, HandModel], grasps: dict[str, GraspSet],
                      part: Part, regrasp_params: RegraspParams = RegraspParams(), grasp_params: GraspParams = GraspParams(),
                      ik_params: IKParams = IKParams(), workers: int = 1, seed: int = 0,
                      progress: Progress | None = None) -> RegraspSet:
    """DP of a ``part`` (its mesh and centre of mass) for a robot and its grasps."""
    T_world_object = handover_poses(regrasp_params)
    reach = {side: reachability(robot, side, grasps[side], T_world_object, (part.vertices, part.faces), grasp_params,
                                workers, seed, ik_params, progress) for side in SIDES}
    T_plane_object, margin = rest_poses(part)
    rest_free = {side: pack_bits(rest_clearance(hands[side], grasps[side], T_plane_object, grasp_params))
                 for side in SIDES}
    if progress:
        progress("hand pairs", 0, 1)
    free = hands_free_table(hands, grasps, grasp_params)
    if progress:
        progress("hand pairs", 1, 1)
    return RegraspSet(T_world_object=T_world_object, reach=reach, hands_free=pack_bits(free),
                      n_left=grasps["left"].count, T_plane_object=T_plane_object, rest_margin=margin,
                      rest_free=rest_free)

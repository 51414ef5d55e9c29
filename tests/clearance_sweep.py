"""The smallest clearance of each clearance class along a plan's motion, measured densely with coal distances.

Written apart from the motion layer: the rows of each segment are sampled every ``STEP`` rad of
joint travel on the straight lines between them, the object follows the first holding arm's
tool by pinocchio's frame FK, and each pair's distance is coal's (``pinocchio.computeDistance``)
for the pairs within ``NEAR`` of each other (found by a collision query with that security
margin, asked only of the pairs whose bounding spheres come that near; farther pairs are clear
by more than any margin). The class of each pair comes from
the segment's kind and holding as docs/clearance.md states them (the planner's
``PairClasses`` table of geometry parts is reused for the labels only). Used by
tests/test_clearance.py and bench/clearance.py.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from dualarm_cli.io.robotfile import SIDES
from dualarm_cli.poses import pose_from_json
from dualarm_cli.robot.clearance import GRASP, MarginContext

from motion_sweep import dense

STEP = 0.002          # rad (m for fingers) between samples
NEAR = 0.03           # m: pairs farther apart than this are not measured
NEAR_KINDS = {"approach", "grasp", "release", "retreat"}
GRASP_CHANGES = {"grasp", "handover", "release"}


def context_of(seg: dict) -> MarginContext:
    """The margins' context of a plan segment (JSON) as docs/clearance.md defines it."""
    holding = tuple(s for s in SIDES if s in seg["holding"])
    # where both arms move, an arm whose task (``tasks``) is not the segment's kind (a transit) is judged as travelling
    own = tuple(s for s in seg["arms"] if seg.get("tasks", {}).get(s, seg["kind"]) == seg["kind"])
    others = tuple(s for s in own if s not in holding)
    closing = others if seg["kind"] in GRASP_CHANGES else ()
    taking = others if seg["kind"] in ("approach", "retreat") else ()
    # hand_fixture_near: the moving grippers in a place, and in an approach, grasp, release or retreat while the
    # object rests; hand_hand: one hand holds while the other takes, closes, opens or leaves (a handover)
    near = own if seg["kind"] == "place" else others if seg["kind"] in NEAR_KINDS and not holding else ()
    handover = len(holding) == 1 and len(set(closing) | set(taking)) == 1
    return MarginContext(holding, closing, taking, near, handover)


def smallest(answer: dict, checker, robot) -> dict[str, tuple[float, float, str]]:
    """Class -> (distance m, the margin it is judged against there m, where) at the sample where the distance exceeds
    the margin the least, over the whole motion (a class nowhere within ``NEAR``: absent)."""
    plan_margins = answer.get("margins", {})
    gm = checker.geometry_model
    gd = pin.GeometryData(gm)
    data = checker.model.createData()
    centres, radii, first, second = bounding_spheres(gm)
    out: dict[str, tuple[float, float, str]] = {}
    for k, seg in enumerate(answer["motion"]["segments"]):
        ctx = context_of(seg)
        classes = checker.pair_classes.classes(ctx)
        holding = {s: pose_from_json(h["T_object_tool"]) for s, h in seg["holding"].items()}
        fingers_off = tuple(s for s in SIDES if s in holding or s in ctx.closing)
        mask = checker.pair_mask(holding=fingers_off if checker.has_object else None,
                                 object_fixtures=bool(holding) and seg["kind"] not in ("lift", "place"))
        mask &= classes != GRASP
        for n in range(len(mask)):
            gd.collisionRequests[n].security_margin = NEAR
        margins = {**plan_margins, **seg.get("margins", {})}
        for x in dense(np.array(seg["q"]), STEP):
            T = None
            if checker.has_object:
                if holding:
                    side = next(s for s in SIDES if s in holding)
                    pin.framesForwardKinematics(robot.model, robot.data, x)
                    T_world_tool = robot.data.oMf[robot.model.getFrameId(robot.spec.arms[side].tool_frame)].homogeneous
                    T = T_world_tool @ np.linalg.inv(holding[side])
                else:
                    T = pose_from_json(seg["object_pose"])
            q_full = checker.full_configuration(x[None], None if T is None else T[None])[0]
            pin.updateGeometryPlacements(checker.model, data, gm, gd, q_full)
            world = np.array([M.act(c) for M, c in zip(gd.oMg, centres)])
            apart = np.linalg.norm(world[first] - world[second], axis=1) - radii[first] - radii[second]
            for n in np.flatnonzero(mask & (apart < NEAR)):   # the others are farther apart than NEAR: no contact
                if not pin.computeCollision(gm, gd, int(n)):    # coal's query with the security margin NEAR
                    continue
                d = pin.computeDistance(gm, gd, int(n)).min_distance
                c = str(classes[n])
                m = float(margins.get(c, 0.0))
                if c not in out or d - m < out[c][0] - out[c][1]:
                    pair = gm.collisionPairs[int(n)]
                    names = f"{gm.geometryObjects[pair.first].name}/{gm.geometryObjects[pair.second].name}"
                    out[c] = (float(d), m, f"segment {k} ({seg['kind']}) {names}")
    return out


def bounding_spheres(gm) -> tuple[list, np.ndarray, np.ndarray, np.ndarray]:
    """Each geometry's bounding sphere in its own frame (coal's: G centres (3,), radii (G,)) and the two geometries
    of each collision pair (P,): pairs whose spheres are more than ``NEAR`` apart cannot be within it."""
    for g in gm.geometryObjects:
        g.geometry.computeLocalAABB()
    centres = [g.geometry.aabb_center.copy() for g in gm.geometryObjects]
    radii = np.array([g.geometry.aabb_radius for g in gm.geometryObjects])
    pairs = np.array([(p.first, p.second) for p in gm.collisionPairs], dtype=int).reshape(-1, 2)
    return centres, radii, pairs[:, 0], pairs[:, 1]

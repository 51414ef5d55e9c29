"""The continuous clearance guarantee of `dualarm check` (docs/check.md, "Clearance").

Between two checked configurations ``q_a`` and ``q_b`` the robot moves on the straight line in joint space. A
point of a body moves at most ``reach @ |q_s - q_a|`` from where it was at ``q_a`` (:meth:`CheckRobot.carried_reach`;
a carried object is a body on its holder's tool frame, a fixture and a resting object do not move), so the
distance of a pair whose travel bound over the whole piece is ``D`` (the sum of both bodies' bounds, linear in
the joint steps) is, at the point ``s`` a share ``u`` of the way along,

    d(s) >= max(d_a - u D, d_b - (1 - u) D) >= (d_a + d_b - D) / 2,

the two lines crossing at ``u = (d_a - d_b + D) / 2D``; a bound below ``min(d_a, d_b)`` is never needed, so
each piece gets ``min((d_a + d_b - D) / 2, d_a, d_b)``. ``d`` at a sample is python-fcl's distance of the pair, or,
for a pair whose world boxes are farther apart than the margin plus its travel on the pieces around the sample
(plus ``clearance_reach`` at the first samples, to report the nearest pairs), the boxes' gap: a lower bound of
the distance, which is all the bound needs. A piece whose bound is below the margin for some pair, with no
sample below it, is halved and both halves judged again, until the pair is proved at or above its margin, a
configuration below it is found (the class fails there), or the piece's largest joint step reaches
``clearance_floor`` (the class fails as not proved). Touching (distance 0) is below every margin, 0 included.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from ..poses import invert
from .classes import CLASSES, NOT_JUDGED, body_pairs, segment_classes, segment_margins

_REQUEST = fcl.DistanceRequest()


@dataclass
class Nearest:
    """The smallest clearance (m) of a class found at a checked configuration, and where."""

    distance: float
    segment: int
    t: float
    shapes: tuple[str, str]
    margin: float


class Clearances:
    """Per class over a whole motion: the nearest pair found, the smallest proved bound, the first failure."""

    def __init__(self, world):
        self.world, self.names = world, world.body_names()
        self.a, self.b = body_pairs(world)
        self.nearest: list[Nearest | None] = [None] * len(CLASSES)
        self.lower = np.full(len(CLASSES), np.inf)
        self.judged = np.zeros(len(CLASSES), bool)
        self.failure: list[tuple[int, str] | None] = [None] * len(CLASSES)
        self.samples = self.added = self.queries = 0

    def fail(self, c: int, segment: int, detail: str) -> None:
        if self.failure[c] is None:
            self.failure[c] = (segment, detail)

    def to_json(self) -> dict:
        out = {}
        for c, name in enumerate(CLASSES):
            if not self.judged[c]:
                out[name] = None
                continue
            near = self.nearest[c]
            verdict = "proved" if self.failure[c] is None else (
                "not proved" if "not proved" in self.failure[c][1] else "below")
            out[name] = {"clearance": None if near is None else near.distance,
                         "segment": None if near is None else near.segment,
                         "t": None if near is None else near.t,
                         "shapes": None if near is None else list(near.shapes),
                         "margin": None if near is None else near.margin,
                         "lower_bound": float(self.lower[c]), "verdict": verdict}
        return out


class SegmentClearance:
    """The clearance of one segment: its judged pairs, their classes, margins and travel bounds."""

    def __init__(self, cell, segments, i: int, q: np.ndarray, t: np.ndarray, clear: Clearances, place_object):
        self.cell, self.i, self.clear, self.place_object = cell, i, clear, place_object
        world, robot, seg = cell.world, cell.robot, segments[i]
        cls = segment_classes(cell, segments, i, q, clear.a, clear.b, cell.doc.is_plan)
        keep = cls != NOT_JUDGED
        self.a, self.b, self.cls = clear.a[keep], clear.b[keep], cls[keep]
        clear.judged[np.unique(self.cls)] = True
        self.class_margin = segment_margins(cell.doc, seg)
        self.margin = self.class_margin[self.cls]
        reach = [robot.reach, np.zeros((len(world.fixtures), len(robot.names)))]
        if world.object is not None:
            reach.append(self._object_reach(seg)[None])
        reach = np.vstack(reach)
        # (P, nq): m per rad (or m) of each joint; a joint carrying both bodies moves them as one and is left out
        self.reach = np.where((reach[self.a] > 0) & (reach[self.b] > 0), 0.0, reach[self.a] + reach[self.b])
        self.bodies = world.bodies
        self.floor, self.extra = cell.params.clearance_floor, cell.params.clearance_reach

    def _object_reach(self, seg) -> np.ndarray:
        if not seg.holding:
            return np.zeros(len(self.cell.robot.names))
        side = next(s for s in ("right", "left") if s in seg.holding)
        robot = self.cell.robot
        return robot.carried_reach(robot.tool_frame[side], invert(seg.holding[side].T_object_tool),
                                   self.cell.world.object.mesh.vertices)

    def run(self, Q: np.ndarray, T: np.ndarray) -> None:
        """Judge the straight pieces between the swept configurations ``Q`` (K, nq) at times ``T`` (K,)."""
        everything = np.arange(len(self.a))
        if not len(everything):
            return
        travel = np.abs(np.diff(Q, axis=0)) @ self.reach.T                 # (K - 1, P)
        around = np.vstack([travel[:1], np.maximum(travel[:-1], travel[1:]), travel[-1:]]) if len(travel) else \
            np.zeros((1, len(everything)))
        L = [self._sample(Q[k], T[k], everything, self.margin + around[k] + self.extra) for k in range(len(Q))]
        for k in range(len(Q) - 1):
            self._piece(Q[k], Q[k + 1], T[k], T[k + 1], L[k], L[k + 1], everything)

    def _sample(self, q, t, idx, need) -> np.ndarray:
        """Lower bounds (len(idx),) of the distances of pairs ``idx`` at ``q``: python-fcl's where the boxes are
        nearer than ``need``, else the boxes' gap."""
        world, robot, clear = self.cell.world, self.cell.robot, self.clear
        robot.frames(q)
        robot.shape_poses()
        self.place_object(q)
        clear.samples += 1
        centre, half = world.boxes()
        a, b = self.a[idx], self.b[idx]
        gap = np.linalg.norm(np.maximum(np.abs(centre[a] - centre[b]) - half[a] - half[b], 0.0), axis=1)
        near = np.flatnonzero(gap < need)
        n = len(robot.shapes)
        for i in np.unique(np.concatenate([a[near], b[near]])):
            if i < n:
                robot.place_shape(int(i))
        for k in near:
            gap[k] = d = self._distance(a[k], b[k])
            self._record(int(self.cls[idx[k]]), d, t, a[k], b[k])
        return gap

    def _distance(self, a: int, b: int) -> float:
        """python-fcl's distance (m) of bodies ``a`` and ``b``: 0 when they touch or overlap (no depth for meshes)."""
        self.clear.queries += 1
        # python-fcl answers -1 for some overlapping pairs (a primitive and a mesh): contact, not a depth
        return max(float(fcl.distance(self.bodies[a], self.bodies[b], _REQUEST, fcl.DistanceResult())), 0.0)

    def _record(self, c: int, d: float, t: float, a: int, b: int) -> None:
        clear, margin = self.clear, float(self.class_margin[c])
        if clear.nearest[c] is None or d < clear.nearest[c].distance:
            clear.nearest[c] = Nearest(d, self.i, float(t), (clear.names[a], clear.names[b]), margin)
        if d < margin or d <= 0:
            what = "touch or overlap (python-fcl gives no depth)" if d <= 0 else f"are {d * 1000:.3f} mm apart"
            clear.fail(c, self.i, f"{clear.names[a]} and {clear.names[b]} {what} at t = {t:.4f} s, below the "
                       f"{CLASSES[c]} margin {margin * 1000:g} mm")

    def _piece(self, qa, qb, ta, tb, La, Lb, idx) -> None:
        D = self.reach[idx] @ np.abs(qb - qa)
        lb = np.minimum(np.minimum(La, Lb), (La + Lb - D) / 2)
        m = self.margin[idx]
        ok = (lb >= m) & (lb > 0)
        cls = self.cls[idx]
        failed = np.array([f is not None for f in self.clear.failure])[cls]
        open_ = ~ok & ~failed
        at_floor = float(np.max(np.abs(qb - qa))) <= self.floor
        settled = ~open_ | at_floor
        np.minimum.at(self.clear.lower, cls[settled], lb[settled])
        if not open_.any():
            return
        if at_floor:
            k = int(np.flatnonzero(open_)[np.argmin((lb - m)[open_])])
            c, a, b = int(cls[k]), self.clear.names[self.a[idx[k]]], self.clear.names[self.b[idx[k]]]
            self.clear.fail(c, self.i, f"not proved: between t = {ta:.4f} and {tb:.4f} s the bound leaves "
                            f"{lb[k] * 1000:.3f} mm between {a} and {b}, below the {CLASSES[c]} margin "
                            f"{m[k] * 1000:g} mm, though no configuration checked is below it (pieces of "
                            f"{self.floor:g} rad)")
            return
        sub = np.flatnonzero(open_)
        qm, tm = (qa + qb) / 2, (ta + tb) / 2
        self.clear.added += 1
        Lm = self._sample(qm, tm, idx[sub], m[sub] + D[sub] / 2)
        self._piece(qa, qm, ta, tm, La[sub], Lm, idx[sub])
        self._piece(qm, qb, tm, tb, Lm, Lb[sub], idx[sub])



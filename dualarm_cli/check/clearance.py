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
On each piece the bound is tightened: a body's distance from a revolute joint's axis is at most its boxes'
corners' distance at either end plus how far the joints below move it. A class that fails is then searched,
best piece first, for its smallest clearance (:meth:`SegmentClearance._search`).
"""

from __future__ import annotations

from dataclasses import dataclass

import heapq
import itertools

import fcl
import numpy as np

from ..poses import invert
from .classes import CLASSES, NOT_JUDGED, body_pairs, segment_classes, segment_margins

_REQUEST = fcl.DistanceRequest()
_SIGNED = fcl.DistanceRequest(enable_signed_distance=True)      # the depth of two overlapping primitives
_PRIMITIVES = (fcl.Box, fcl.Cylinder, fcl.Sphere)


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
        self.names = world.body_names()
        self.a, self.b = body_pairs(world)
        self.nearest: list[Nearest | None] = [None] * len(CLASSES)
        self.lower = np.full(len(CLASSES), np.inf)
        self.judged = np.zeros(len(CLASSES), bool)
        self.failure: list[tuple[int, str] | None] = [None] * len(CLASSES)     # (segment, detail)
        self.verdict = ["proved"] * len(CLASSES)
        self.samples = self.added = self.queries = self.reused = 0

    def fail(self, c: int, segment: int, detail: str, verdict: str = "below") -> None:
        if self.failure[c] is None:
            self.failure[c], self.verdict[c] = (segment, detail), verdict

    def to_json(self) -> dict:
        out = {}
        for c, name in enumerate(CLASSES):
            if not self.judged[c]:
                out[name] = None
                continue
            near = self.nearest[c]
            out[name] = {"clearance": None if near is None else near.distance,
                         "segment": None if near is None else near.segment,
                         "t": None if near is None else near.t,
                         "shapes": None if near is None else list(near.shapes),
                         "margin": None if near is None else near.margin,
                         "lower_bound": float(self.lower[c]), "verdict": self.verdict[c]}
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
        self.static = np.vstack(reach)                                     # (B, nq), any configuration
        # a joint carrying both bodies of a pair moves them as one: it is left out of the pair's bound
        self.shared = (self.static[self.a] > 0) & (self.static[self.b] > 0)   # (P, nq)
        self.reach = np.where(self.shared, 0.0, self.static[self.a] + self.static[self.b])
        self.revolute = np.zeros(len(robot.names), bool)
        self.revolute[robot.revolute_q] = True
        self.moves = self.static.any(axis=1)                                   # the bodies some joint moves
        self.bodies, self.shapes = world.bodies, len(robot.shapes)
        self.primitive = np.array([isinstance(g, _PRIMITIVES) for g in robot.geometries]      # fixtures, object: meshes
                                  + [False] * (len(self.bodies) - len(robot.geometries)))
        params = cell.params
        self.floor, self.extra, self.tolerance = params.clearance_floor, params.clearance_reach, params.clearance_tolerance

    def _object_reach(self, seg) -> np.ndarray:
        if not seg.holding:
            return np.zeros(len(self.cell.robot.names))
        side = next(s for s in ("right", "left") if s in seg.holding)
        robot = self.cell.robot
        return robot.carried_reach(robot.tool_frame[side], invert(seg.holding[side].T_object_tool),
                                   self.cell.world.object.mesh.vertices)

    def run(self, Q: np.ndarray, T: np.ndarray, probe=lambda k: None) -> None:
        """Judge the straight pieces between the swept configurations ``Q`` (K, nq) at times ``T`` (K,); ``probe(k)``
        is called with the robot and the object placed at configuration ``k`` (the sweep's collision claims share
        its kinematics and boxes)."""
        everything = np.arange(len(self.a))
        if not len(everything):
            for k in range(len(Q)):
                self.cell.world.set_configuration(Q[k])
                self.place_object(Q[k])
                probe(k)
            return
        steps = [self._step((Q[k], T[k]), (Q[k + 1], T[k + 1])) for k in range(len(Q) - 1)]
        travel = np.array(steps).reshape(-1, Q.shape[1]) @ self.reach.T       # (K - 1, P)
        around = np.vstack([travel[:1], np.maximum(travel[:-1], travel[1:]), travel[-1:]]) if len(travel) else \
            np.zeros((1, len(everything)))
        ends = []
        for k in range(len(Q)):
            ends.append(self._sample(Q[k], T[k], everything, self.margin + around[k] + self.extra))
            probe(k)
        self.waiting: list = []                 # (bound, tie, end a, end b, pairs): pieces for _search
        self.tie = itertools.count()            # unique, so that equal bounds never compare the arrays behind them
        for k in range(len(Q) - 1):
            self._piece(ends[k], ends[k + 1], everything)
        self._search()

    def _sample(self, q, t, idx, need) -> tuple:
        """An end of a piece: ``(q, t, L, R)`` with ``L`` lower bounds (len(idx),) of the distances of pairs ``idx`` at
        ``q`` (python-fcl's where the boxes are nearer than ``need``, else the boxes' gap) and ``R`` (B, nq) each
        body's farthest box corner from each revolute joint's axis there. What was found at a configuration bitwise
        equal in this segment (:attr:`Cell.found`: the row sweep's, for the controller's curve through the rows) is
        taken again; the robot is placed at ``q`` only for what is not."""
        clear = self.clear
        clear.samples += 1
        a, b = self.a[idx], self.b[idx]
        known = self.cell.found.setdefault((self.i, np.asarray(q, dtype=float).tobytes()), {})
        whole = len(idx) == len(self.a)             # every pair: the gaps and R kept for the controller's pass
        placed = not (whole and "gap" in known)
        if not placed:
            gap, R = known["gap"].copy(), known["R"]
        else:
            centre, half = self._place(q)
            gap = np.linalg.norm(np.maximum(np.abs(centre[a] - centre[b]) - half[a] - half[b], 0.0), axis=1)
            R = np.zeros_like(self.static)          # only the rows of the bodies of pairs idx are read
            used = np.zeros(len(R), bool)
            used[a] = used[b] = True
            used = np.flatnonzero(used & self.moves)
            R[used] = self.cell.robot.axis_distances(centre[used, None, :] + _SIGNS[None] * half[used, None, :])
            if whole:
                known["gap"], known["R"] = gap.copy(), R
        for k in np.flatnonzero(gap < need):
            pair = (int(a[k]), int(b[k]))
            d = known.get(pair)
            if d is None:
                if not placed:
                    self._place(q)
                    placed = True
                d = known[pair] = self._distance(*pair)
            else:
                clear.reused += 1
            gap[k] = d
            self._record(int(self.cls[idx[k]]), d, t, a[k], b[k])
        return q, t, gap, R

    def _place(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The robot and the object at ``q`` (nothing done again where they are), and every body's world box."""
        self.cell.world.set_configuration(q)
        self.place_object(q)
        return self.cell.world.boxes()

    def _distance(self, a: int, b: int) -> float:
        """python-fcl's signed distance (m) of bodies ``a`` and ``b``: minus the depth when two primitives overlap, 0
        when a mesh touches or overlaps anything (python-fcl gives meshes no depth, and -1 for some)."""
        self.clear.queries += 1
        both = self.primitive[a] and self.primitive[b]
        body = lambda i: self.cell.robot.place_shape(i) if i < self.shapes else self.bodies[i]  # noqa: E731
        d = float(fcl.distance(body(a), body(b), _SIGNED if both else _REQUEST, fcl.DistanceResult()))
        return d if d >= 0 or both else 0.0

    def _record(self, c: int, d: float, t: float, a: int, b: int) -> None:
        clear, margin = self.clear, float(self.class_margin[c])
        if clear.nearest[c] is None or d < clear.nearest[c].distance:
            clear.nearest[c] = Nearest(d, self.i, float(t), (clear.names[a], clear.names[b]), margin)
        if d < margin or d <= 0:
            what = f"are {d * 1000:.3f} mm apart" if d > 0 else f"overlap by {-d * 1000:.3f} mm" if d < 0 else \
                "touch or overlap (python-fcl gives a mesh no depth)"
            clear.fail(c, self.i, f"{clear.names[a]} and {clear.names[b]} {what} at t = {t:.4f} s, below the "
                       f"{CLASSES[c]} margin {margin * 1000:g} mm")

    def _bounds(self, ea, eb, idx) -> tuple[np.ndarray, np.ndarray]:
        """The travel bounds ``D`` (len(idx),) of pairs ``idx`` over the piece between ends ``ea`` and ``eb``, and their
        distance bounds ``lb`` all along it. A body's distance from a revolute joint's axis is at most its distance at
        either end plus how far the joints below move it (the joint's frame carries the axis), and at most its bound
        for any configuration."""
        (_, _, La, Ra), (_, _, Lb, Rb) = ea, eb
        dq = self._step(ea, eb)
        below = (self.static * dq) @ self.cell.robot.below.T                  # (B, nq): travel by joints below
        body = np.where(self.revolute, np.minimum(self.static, np.minimum(Ra, Rb) + below), self.static)
        body = np.where(self.static > 0, body, 0.0)
        pair = np.where(self.shared[idx], 0.0, body[self.a[idx]] + body[self.b[idx]])
        D = pair @ dq
        return D, np.minimum(np.minimum(La, Lb), (La + Lb - D) / 2)

    def _step(self, ea, eb) -> np.ndarray:
        """How far each joint moves (nq,) over the piece between ends ``ea`` and ``eb``: on a straight line, |dq|."""
        return np.abs(eb[0] - ea[0])

    def _middle(self, ea, eb) -> tuple[np.ndarray, float]:
        """The configuration and time halfway along a piece: the straight line's midpoint."""
        return (ea[0] + eb[0]) / 2, (ea[1] + eb[1]) / 2

    def _half(self, ea, eb, idx, need) -> tuple:
        """The end halfway along a piece, sampled for pairs ``idx``."""
        self.clear.added += 1
        return self._sample(*self._middle(ea, eb), idx, need)

    def _piece(self, ea, eb, idx) -> None:
        """Judge the straight piece between ends ``ea`` and ``eb`` (:meth:`_sample`) for pairs ``idx``: halve it while
        a pair of a class that has not failed is below its margin; the pairs of a failed class that might be nearer
        than its nearest so far wait for :meth:`_search`."""
        clear = self.clear
        D, lb = self._bounds(ea, eb, idx)
        m, cls = self.margin[idx], self.cls[idx]
        failed = np.array([f is not None for f in clear.failure])[cls]
        at_floor = float(np.max(np.abs(eb[0] - ea[0]))) <= self.floor
        nearer = failed & (lb < self._goal(idx))
        if nearer.any() and not at_floor:
            heapq.heappush(self.waiting, (float(lb[nearer].min()), next(self.tie),
                                          _sub(ea, nearer), _sub(eb, nearer), idx[nearer]))
        open_ = ~failed & ((lb < m) | (lb <= 0))
        settled = ~open_ | at_floor
        np.minimum.at(clear.lower, cls[settled], lb[settled])
        if not open_.any():
            return
        if at_floor:
            k = int(np.flatnonzero(open_)[np.argmin((lb - m)[open_])])
            c, a, b = int(cls[k]), clear.names[self.a[idx[k]]], clear.names[self.b[idx[k]]]
            clear.fail(c, self.i, f"not proved: between t = {ea[1]:.4f} and {eb[1]:.4f} s the bound leaves "
                       f"{lb[k] * 1000:.3f} mm between {a} and {b}, below the {CLASSES[c]} margin "
                       f"{m[k] * 1000:g} mm, though no configuration checked is below it (pieces of "
                       f"{self.floor:g} rad)", "not proved")
            return
        sub = np.flatnonzero(open_)
        em = self._half(ea, eb, idx[sub], m[sub] + D[sub] / 2)
        self._piece(_sub(ea, sub), em, idx[sub])
        self._piece(em, _sub(eb, sub), idx[sub])

    def _goal(self, idx: np.ndarray) -> np.ndarray:
        """Per pair ``idx`` of a failed class: a distance below which a nearer pair than the class's nearest could be
        (``clearance_tolerance`` nearer), none below 0 unless both bodies are primitives (a depth)."""
        nearest = np.array([-np.inf if n is None else n.distance - self.tolerance for n in self.clear.nearest])
        goal = nearest[self.cls[idx]]
        return np.where((goal > 0) | (self.primitive[self.a[idx]] & self.primitive[self.b[idx]]), goal, -np.inf)

    def _search(self) -> None:
        """The smallest clearance of each failed class, best first: the waiting piece with the smallest bound is
        halved until no piece can hold a pair nearer than the nearest found (to ``clearance_tolerance``), or after
        ``clearance_search`` halvings; the bounds of the pieces left are the class's ``lower_bound``."""
        budget = self.cell.params.clearance_search
        while self.waiting:
            _, _, ea, eb, idx = heapq.heappop(self.waiting)
            D, lb = self._bounds(ea, eb, idx)
            keep = lb < self._goal(idx)
            np.minimum.at(self.clear.lower, self.cls[idx][~keep], lb[~keep])
            if not keep.any():
                continue
            if budget <= 0 or float(np.max(np.abs(eb[0] - ea[0]))) <= self.floor:
                np.minimum.at(self.clear.lower, self.cls[idx][keep], lb[keep])
                continue
            budget -= 1
            ea, eb, idx, D = _sub(ea, keep), _sub(eb, keep), idx[keep], D[keep]
            em = self._half(ea, eb, idx, self._goal(idx) + D / 2)
            for piece in ((ea, em), (em, eb)):
                _, lb = self._bounds(*piece, idx)
                heapq.heappush(self.waiting, (float(lb.min()), next(self.tie), *piece, idx))


def _sub(end: tuple, keep) -> tuple:
    """An end's bounds for a subset ``keep`` of its pairs."""
    q, t, L, R = end
    return q, t, L[keep], R


_SIGNS = np.array(np.meshgrid([-1.0, 1.0], [-1.0, 1.0], [-1.0, 1.0])).reshape(3, -1).T      # a box's 8 corners

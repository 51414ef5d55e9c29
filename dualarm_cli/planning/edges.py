"""The edge kinds of the manipulation graph: one class per kind of motion between two nodes.

Every kind answers, for a node of the search (a :class:`Visit`), which edges leave it, as
:class:`Fanout` batches whose edges come out cheapest first (so a node with a thousand
successors costs the search one heap entry, not a thousand). A new kind of grasp change is
a new subclass of :class:`EdgeKind` added to :data:`EDGE_KINDS`.

- :class:`Pick`: the robot takes the object at the start (one hand, or both);
- :class:`Transfer`: the holding hands carry the object to the goal, a put-down placement, or
  a pose of ``DP`` (where a grasp change must follow);
- :class:`AirJoin`: the free hand takes the object at a ``DP`` pose (a handover, if the first
  hand then lets go; a ``join`` if both carry on);
- :class:`AirLeave`: one of two hands lets go at a ``DP`` pose;
- :class:`RestRegrasp`: the object lies at a put-down placement; the hand(s) let go and take it
  again with other grasps (``place-regrasp`` with one hand, also the same hand with another
  grasp; ``both-place-regrasp`` with both);
- :class:`RestJoin`, :class:`RestLeave`: a second hand takes the resting object, or one of two
  lets it go, the other keeping its grasp.

Weights are durations in seconds (:mod:`.costs`). Arrays ``(K,)`` run over the candidate
edges of one fanout.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Iterator

import numpy as np

from ..io.robotfile import SIDES
from .states import AirPose, Goal, Node, OneHand, Phase, TableRest, TwoHands

if TYPE_CHECKING:
    from .graph import ManipulationGraph

HANDOVER, JOIN, LEAVE, PLACE_REGRASP, BOTH_PLACE_REGRASP = (
    "handover", "join", "leave", "place-regrasp", "both-place-regrasp")
CHANGES = (HANDOVER, PLACE_REGRASP, BOTH_PLACE_REGRASP, JOIN, LEAVE)


@dataclass(frozen=True)
class Visit:
    """A search state: ``node`` after ``progress`` grasp changes (or tokens of a forced sequence)."""

    node: Node
    progress: int


@dataclass(frozen=True)
class Edge:
    """One edge the search takes: ``kind`` from ``source`` (None: the robot's initial posture) to ``target``.

    ``cost`` (s) is its estimated duration; ``finish`` (s) the part of it no motion edge plans
    (the release at the goal); ``token`` the grasp change it makes (None for none).
    """

    kind: EdgeKind
    source: Visit | None
    target: Visit
    cost: float
    finish: float = 0.0
    token: str | None = None


class Fanout:
    """Edges of one kind out of one visit, cheapest first: ``costs`` ``(K,)`` plus lower bounds ``h`` ``(K,)``.

    ``build(k)`` makes edge ``k`` (an index into ``costs``) only when the search reaches it.
    """

    __slots__ = ("g", "order", "f", "at", "build", "costs")

    def __init__(self, g: float, costs: np.ndarray, h: np.ndarray, build: Callable[[int, float], Edge | None]):
        self.g = g
        self.costs = np.asarray(costs, dtype=float)
        f = self.costs + h
        self.order = np.argsort(f, kind="stable")
        self.f = g + f[self.order]
        self.at = 0
        self.build = build

    def __len__(self) -> int:
        return len(self.order)

    def next_f(self) -> float:
        return float(self.f[self.at])

    def take(self) -> Edge | None:
        k = int(self.order[self.at])
        self.at += 1
        return self.build(k, float(self.costs[k]))

    @property
    def exhausted(self) -> bool:
        return self.at >= len(self.order)


class EdgeKind:
    """A kind of edge; :meth:`fanouts` yields the batches of edges it has out of ``visit``."""

    name = ""

    def fanouts(self, graph: ManipulationGraph, visit: Visit, g: float) -> Iterator[Fanout]:
        raise NotImplementedError

    def check(self, graph: ManipulationGraph, edge: Edge) -> bool:
        """The lazy feasibility test of the edge's target posture (collision, two-handed hold)."""
        return graph.posture_ok(edge.target.node)

    def superseded(self, graph: ManipulationGraph, edge: Edge, closed) -> bool:
        """Whether every way on from the edge's target leads into visits the search has ``closed`` (reached at
        their least cost): then taking the edge cannot improve the plan, as if its target were closed."""
        return False


class Pick(EdgeKind):
    """From the robot's initial posture to the pick: a hand (or both) transits, approaches and closes."""

    name = "pick"

    def __init__(self, holdings: tuple[str, ...]):
        self.holdings = holdings        # "right", "left", "both"

    def fanouts(self, graph, visit, g):
        start = graph.start
        for name in self.holdings:
            if name in SIDES:
                s, take = graph.reach(name, start), graph.take(name, start)
                h = graph.h_one(name, start, np.arange(len(s.grasp)), 0)
                yield Fanout(0.0, take, h, lambda k, c, s=s, name=name: Edge(
                    self, None, Visit(Node(start, OneHand(name, int(s.grasp[k])), Phase.READY), 0), c))
            else:
                pairs = graph.pairs(start)
                if pairs is not None:
                    i, j, cost = pairs
                    yield Fanout(0.0, cost, graph.h_pair(start, i, j, 0), lambda k, c, i=i, j=j: Edge(
                        self, None, Visit(Node(start, TwoHands(int(i[k]), int(j[k])), Phase.READY), 0), c))

    def check(self, graph, edge):
        return graph.posture_ok(edge.target.node)


class Transfer(EdgeKind):
    """The holding hands carry the object from one state to another, grasps unchanged."""

    name = "transfer"

    def fanouts(self, graph, visit, g):
        node, budget = visit.node, graph.budget
        if node.phase is Phase.ARRIVED:
            return
        if node.phase is Phase.JOINED and not budget.pending(visit.progress, JOIN):
            return
        H, source = node.holding, node.state
        if budget.done(visit.progress) and not isinstance(source, Goal):
            cost = graph.carry(H, source, graph.goal)
            if cost is not None:
                finish = graph.release_all(H, graph.goal)
                yield Fanout(g, np.array([cost + finish]), np.zeros(1), lambda k, c: Edge(
                    self, visit, Visit(Node(graph.goal, H, Phase.ARRIVED), visit.progress), c, finish=finish))
        one = isinstance(H, OneHand)
        # two hands go to a DP pose only to let one go there, which an object too heavy for one arm cannot
        if not isinstance(source, AirPose) and (one or graph.one_hand_ok):
            if budget.may_change(visit.progress, (HANDOVER, JOIN) if one else (LEAVE,)):
                yield from graph.air_fanouts(self, visit, g)
        at_rest = (PLACE_REGRASP, JOIN) if one else (BOTH_PLACE_REGRASP, LEAVE) if graph.one_hand_ok \
            else (BOTH_PLACE_REGRASP,)
        if budget.may_change(visit.progress, at_rest):
            yield graph.deferred_tables(self, visit, g)

    def check(self, graph, edge):
        return graph.posture_ok(edge.target.node)


class AirJoin(EdgeKind):
    """At a ``DP`` pose the free hand takes the object (grasp pairs of DP's hand-pair table)."""

    name = "air join"

    def fanouts(self, graph, visit, g):
        node = visit.node
        if node.phase is not Phase.ARRIVED or not isinstance(node.state, AirPose) or not isinstance(node.holding, OneHand):
            return
        if not graph.budget.may_change(visit.progress, (HANDOVER, JOIN)):
            return
        H, m = node.holding, node.state
        b = H.other
        s = graph.reach(b, m)
        ok = graph.free_with(H, s.grasp)
        rows = np.flatnonzero(ok)
        if not len(rows):
            return
        cost = graph.take(b, m)[rows]
        budget, inf = graph.budget, np.full(len(rows), np.inf)
        # then the first hand lets go (a handover) or both carry on (a join)
        over = (graph.release(H.side, m, H.grasp) + graph.h_one(b, m, rows, visit.progress + 1)
                if budget.allows(visit.progress, HANDOVER) else inf)
        join = graph.h_join(H, m, s.grasp[rows], visit.progress + 1) if budget.allows(visit.progress, JOIN) else inf
        yield Fanout(g, cost, np.minimum(over, join), lambda k, c: Edge(
            self, visit, Visit(Node(m, TwoHands.of(H, int(s.grasp[rows[k]])), Phase.JOINED, by=b),
                               visit.progress + 1), c, token=JOIN))

    def check(self, graph, edge):
        return True       # the two-handed posture is checked when the search takes an edge out of it

    def superseded(self, graph, edge, closed):
        """Unless both may carry on (a ``join``), the only way on is the handover to the joining hand's one-hand
        visit at this pose, which many first hands' grasps share: once one of them reached it, the rest are moot."""
        target = edge.target
        if graph.budget.pending(target.progress, JOIN):
            return False
        node = target.node
        keep = node.holding.keep(node.by)
        return Visit(Node(node.state, keep, Phase.READY), target.progress) in closed


class AirLeave(EdgeKind):
    """At a ``DP`` pose one of two hands lets go: a handover if it is the hand that held the object before."""

    name = "air leave"

    def fanouts(self, graph, visit, g):
        node, budget = visit.node, graph.budget
        if not isinstance(node.state, AirPose) or not isinstance(node.holding, TwoHands):
            return
        if node.phase is Phase.JOINED:
            if not budget.pending(visit.progress, HANDOVER):
                return
            leaving, progress, token = [s for s in SIDES if s != node.by], visit.progress, HANDOVER
        elif node.phase is Phase.ARRIVED:
            if not budget.allows(visit.progress, LEAVE):
                return
            leaving, progress, token = list(SIDES), visit.progress + 1, LEAVE
        else:
            return
        if not graph.one_hand_ok:
            return
        H, m = node.holding, node.state
        for side in leaving:
            keep = H.keep(SIDES[1 - SIDES.index(side)])
            cost = graph.release(side, m, H.arms()[side])
            h = graph.h_one(keep.side, m, np.array([graph.row(keep.side, keep.grasp, m)]), progress)
            yield Fanout(g, np.array([cost]), h, lambda k, c, keep=keep: Edge(
                self, visit, Visit(Node(m, keep, Phase.READY), progress), c, token=token))


class RestChange(EdgeKind):
    """Grasp changes while the object lies at a put-down placement (the base of the three rest kinds)."""

    def applies(self, visit: Visit) -> bool:
        node = visit.node
        return node.phase is Phase.ARRIVED and isinstance(node.state, TableRest)


class RestRegrasp(RestChange):
    """Let go and take again: one hand (either, also the same with another grasp), or both hands."""

    name = "rest regrasp"

    def fanouts(self, graph, visit, g):
        if not self.applies(visit):
            return
        node, p = visit.node, visit.node.state
        H = node.holding
        if isinstance(H, OneHand):
            if not graph.budget.allows(visit.progress, PLACE_REGRASP):
                return
            off = graph.release(H.side, p, H.grasp)
            for b in SIDES:
                s = graph.reach(b, p)
                keep = np.flatnonzero(~((s.grasp == H.grasp) & (b == H.side)))
                if not len(keep):
                    continue
                # the same hand goes from one grasp to the other; the other hand comes from home
                cost = graph.regrasp(b, p, H.grasp, keep) if b == H.side else off + graph.take(b, p)[keep]
                yield Fanout(g, cost, graph.h_one(b, p, keep, visit.progress + 1), lambda k, c, s=s, keep=keep, b=b: Edge(
                    self, visit, Visit(Node(p, OneHand(b, int(s.grasp[keep[k]])), Phase.READY), visit.progress + 1),
                    c, token=PLACE_REGRASP))
        else:
            if not graph.budget.allows(visit.progress, BOTH_PLACE_REGRASP):
                return
            pairs = graph.pairs(p, changed_from=H)
            if pairs is not None:
                i, j, cost = pairs
                yield Fanout(g, cost, graph.h_pair(p, i, j, visit.progress + 1), lambda k, c: Edge(
                    self, visit, Visit(Node(p, TwoHands(int(i[k]), int(j[k])), Phase.READY), visit.progress + 1),
                    c, token=BOTH_PLACE_REGRASP))


class RestJoin(RestChange):
    """The free hand takes the resting object; the holding hand keeps its grasp."""

    name = "rest join"

    def fanouts(self, graph, visit, g):
        if not self.applies(visit) or not isinstance(visit.node.holding, OneHand):
            return
        if not graph.budget.allows(visit.progress, JOIN):
            return
        H, p = visit.node.holding, visit.node.state
        b = H.other
        s = graph.reach(b, p)
        rows = np.flatnonzero(graph.free_with(H, s.grasp))
        if len(rows):
            h = graph.h_join(H, p, s.grasp[rows], visit.progress + 1)
            yield Fanout(g, graph.take(b, p)[rows], h, lambda k, c: Edge(
                self, visit, Visit(Node(p, TwoHands.of(H, int(s.grasp[rows[k]])), Phase.READY), visit.progress + 1),
                c, token=JOIN))


class RestLeave(RestChange):
    """One of two hands lets the resting object go; the other keeps its grasp."""

    name = "rest leave"

    def fanouts(self, graph, visit, g):
        if not self.applies(visit) or not isinstance(visit.node.holding, TwoHands) or not graph.one_hand_ok:
            return
        if not graph.budget.allows(visit.progress, LEAVE):
            return
        H, p = visit.node.holding, visit.node.state
        for side in SIDES:
            keep = H.keep(SIDES[1 - SIDES.index(side)])
            cost = graph.release(side, p, H.arms()[side])
            h = graph.h_one(keep.side, p, np.array([graph.row(keep.side, keep.grasp, p)]), visit.progress + 1)
            yield Fanout(g, np.array([cost]), h, lambda k, c, keep=keep: Edge(
                self, visit, Visit(Node(p, keep, Phase.READY), visit.progress + 1), c, token=LEAVE))


EDGE_KINDS: tuple[EdgeKind, ...] = (Transfer(), AirJoin(), AirLeave(), RestRegrasp(), RestJoin(), RestLeave())

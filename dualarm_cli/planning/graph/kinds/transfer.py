"""Transfer: the holding hands carry the object from one state to another, grasps unchanged.

To the goal (when the strategy lets the plan end), to a pose of ``DP`` (a grasp change in
the air follows there) or to a put-down placement on a fixture (a grasp change at rest
follows). The put-downs are computed only when the search first reaches a transfer to one:
a single stand-in entry (:func:`deferred_tables`) holds their place in the queue until then.
"""

from __future__ import annotations

import numpy as np

from ..edges import Edge, EdgeKind, Fanout, View, Visit
from ..states import AirPose, Goal, Node, OneHand, Phase, TwoHands
from ..strategy import BOTH_PLACE_REGRASP, HANDOVER, JOIN, LEAVE, PLACE_REGRASP


class Transfer(EdgeKind):
    """The holding hands carry the object to the goal, a pose of DP or a put-down."""

    name = "transfer"

    def fanouts(self, view, visit, g):
        node, strategy, tables = visit.node, view.strategy, view.tables
        if node.phase is Phase.ARRIVED:
            return
        if node.phase is Phase.JOINED and not strategy.pending(visit.progress, JOIN):
            return
        H, source = node.holding, node.state
        if strategy.done(visit.progress) and not isinstance(source, Goal):
            cost = tables.carry(H, source, tables.goal)
            if cost is not None:
                finish = tables.release_all(H, tables.goal)
                yield Fanout(g, np.array([cost + finish]), np.zeros(1), lambda k, c: Edge(
                    self, visit, Visit(Node(tables.goal, H, Phase.ARRIVED), visit.progress), c, finish=finish))
        one = isinstance(H, OneHand)
        # two hands go to a DP pose only to let one go there, which an object too heavy for one arm cannot
        if not isinstance(source, AirPose) and (one or view.one_hand_ok):
            if strategy.may_change(visit.progress, (HANDOVER, JOIN) if one else (LEAVE,)):
                yield from air_fanouts(self, view, visit, g)
        at_rest = (PLACE_REGRASP, JOIN) if one else (BOTH_PLACE_REGRASP, LEAVE) if view.one_hand_ok \
            else (BOTH_PLACE_REGRASP,)
        if strategy.may_change(visit.progress, at_rest):
            yield deferred_tables(self, view, visit, g)


def air_fanouts(kind: EdgeKind, view: View, visit: Visit, g: float):
    """Transfers from ``visit`` to the poses of DP where its holding reaches (a grasp change follows there)."""
    H = visit.node.holding
    moves = view.tables.carry_to_air(H, visit.node.state)
    if moves is None:
        return
    poses, move, release, q_there = moves
    h = view.bounds.h_air(H, poses, q_there, release, visit.progress)
    yield Fanout(g, move, h, lambda k, c: Edge(
        kind, visit, Visit(Node(view.tables.air(int(poses[k])), H, Phase.ARRIVED), visit.progress), c))


def deferred_tables(kind: EdgeKind, view: View, visit: Visit, g: float) -> Fanout:
    """One heap entry standing for the put-downs from ``visit``: the placements are computed when it comes up."""
    def expand(k, c):
        view.defer(table_fanouts(kind, view, visit, g))
        return None
    return Fanout(g, np.zeros(1), np.array([view.bounds.h_table(visit.node.holding, visit.node.state, visit.progress)]),
                  expand)


def table_fanouts(kind: EdgeKind, view: View, visit: Visit, g: float):
    """Transfers from ``visit`` to every put-down placement its holding reaches (itself left out)."""
    tables = view.tables
    H, src = visit.node.holding, visit.node.state
    placements = [p for p in tables.placements(two_hands=isinstance(H, TwoHands)) if p is not src]
    costs = [tables.carry(H, src, p) for p in placements]
    keep = [k for k, c in enumerate(costs) if c is not None]
    if keep:
        h = np.array([view.bounds.h_table(H, placements[k], visit.progress, arrived=True) for k in keep])
        yield Fanout(g, np.array([costs[k] for k in keep]), h, lambda k, c: Edge(
            kind, visit, Visit(Node(placements[keep[k]], H, Phase.ARRIVED), visit.progress), c))

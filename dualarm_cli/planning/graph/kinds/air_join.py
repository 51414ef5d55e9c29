"""Air join: at a pose of ``DP`` the free hand takes the object (grasp pairs of DP's hand-pair table).

The first hand then lets go (the change is a handover, :mod:`.air_leave`) or both carry on
(a ``join``)."""

from __future__ import annotations

import numpy as np

from ..edges import Edge, EdgeKind, Fanout, Visit
from ..states import AirPose, Node, OneHand, Phase, TwoHands
from ..strategy import HANDOVER, JOIN


class AirJoin(EdgeKind):
    """The free hand joins the holding one at a pose of DP."""

    name = "air join"
    checks_target = False       # the two-handed posture is checked when the search takes an edge out of it

    def fanouts(self, view, visit, g):
        node, strategy, tables, bounds = visit.node, view.strategy, view.tables, view.bounds
        if node.phase is not Phase.ARRIVED or not isinstance(node.state, AirPose) or not isinstance(node.holding, OneHand):
            return
        if not strategy.may_change(visit.progress, (HANDOVER, JOIN)):
            return
        H, m = node.holding, node.state
        b = H.other
        s = tables.reach(b, m)
        ok = tables.free_with(H, s.grasp)
        rows = np.flatnonzero(ok)
        if not len(rows):
            return
        cost = tables.take(b, m)[rows]
        inf = np.full(len(rows), np.inf)
        # then the first hand lets go (a handover) or both carry on (a join)
        over = (tables.release(H.side, m, H.grasp) + bounds.h_one(b, m, rows, visit.progress + 1)
                if strategy.allows(visit.progress, HANDOVER) else inf)
        join = bounds.h_join(H, m, s.grasp[rows], visit.progress + 1) if strategy.allows(visit.progress, JOIN) else inf
        yield Fanout(g, cost, np.minimum(over, join), lambda k, c: Edge(
            self, visit, Visit(Node(m, TwoHands.of(H, int(s.grasp[rows[k]])), Phase.JOINED, by=b),
                               visit.progress + 1), c, token=JOIN))

    def superseded(self, view, edge, closed):
        """Unless both may carry on (a ``join``), the only way on is the handover to the joining hand's one-hand
        visit at this pose, which many first hands' grasps share: once one of them reached it, the rest are moot."""
        target = edge.target
        if view.strategy.pending(target.progress, JOIN):
            return False
        node = target.node
        keep = node.holding.keep(node.by)
        return Visit(Node(node.state, keep, Phase.READY), target.progress) in closed

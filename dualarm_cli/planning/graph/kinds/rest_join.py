"""Rest join: the free hand takes the object resting at a put-down placement; the holding hand keeps its grasp."""

from __future__ import annotations

import numpy as np

from ..edges import Edge, EdgeKind, Fanout, Visit, at_rest
from ..states import Node, OneHand, Phase, TwoHands
from ..strategy import JOIN


class RestJoin(EdgeKind):
    """A second hand joins at a put-down."""

    name = "rest join"

    def fanouts(self, view, visit, g):
        if not at_rest(visit) or not isinstance(visit.node.holding, OneHand):
            return
        if not view.strategy.allows(visit.progress, JOIN):
            return
        tables = view.tables
        H, p = visit.node.holding, visit.node.state
        b = H.other
        s = tables.reach(b, p)
        rows = np.flatnonzero(tables.free_with(H, s.grasp))
        if len(rows):
            h = view.bounds.h_join(H, p, s.grasp[rows], visit.progress + 1)
            yield Fanout(g, tables.take(b, p)[rows], h, lambda k, c: Edge(
                self, visit, Visit(Node(p, TwoHands.of(H, int(s.grasp[rows[k]])), Phase.READY), visit.progress + 1),
                c, token=JOIN))

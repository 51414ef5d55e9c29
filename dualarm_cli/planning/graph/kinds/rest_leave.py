"""Rest leave: one of two hands lets the object resting at a put-down placement go; the other keeps its grasp."""

from __future__ import annotations

import numpy as np

from ....io.robotfile import SIDES
from ..edges import Edge, EdgeKind, Fanout, Visit, at_rest
from ..states import Node, Phase, TwoHands
from ..strategy import LEAVE


class RestLeave(EdgeKind):
    """One of two hands lets go at a put-down."""

    name = "rest leave"

    def fanouts(self, view, visit, g):
        if not at_rest(visit) or not isinstance(visit.node.holding, TwoHands) or not view.one_hand_ok:
            return
        if not view.strategy.allows(visit.progress, LEAVE):
            return
        tables = view.tables
        H, p = visit.node.holding, visit.node.state
        for side in SIDES:
            keep = H.keep(SIDES[1 - SIDES.index(side)])
            cost = tables.release(side, p, H.arms()[side])
            h = view.bounds.h_one(keep.side, p, np.array([tables.row(keep.side, keep.grasp, p)]), visit.progress + 1)
            yield Fanout(g, np.array([cost]), h, lambda k, c, keep=keep: Edge(
                self, visit, Visit(Node(p, keep, Phase.READY), visit.progress + 1), c, token=LEAVE))

"""Rest regrasp: the object lies at a put-down placement; the hand(s) let go and take it again with other grasps.

``place-regrasp`` with one hand (either hand takes it again, also the same hand with another
grasp); ``both-place-regrasp`` with both (Harada's third kind of regrasp)."""

from __future__ import annotations

import numpy as np

from ....io.robotfile import SIDES
from ..edges import Edge, EdgeKind, Fanout, Visit, at_rest
from ..states import Node, OneHand, Phase, TwoHands
from ..strategy import BOTH_PLACE_REGRASP, PLACE_REGRASP


class RestRegrasp(EdgeKind):
    """Let go and take again at a put-down: one hand, or both hands."""

    name = "rest regrasp"

    def fanouts(self, view, visit, g):
        if not at_rest(visit):
            return
        if isinstance(visit.node.holding, OneHand):
            yield from self._one_hand(view, visit, g)
        else:
            yield from self._both_hands(view, visit, g)

    def _one_hand(self, view, visit, g):
        node, p, tables = visit.node, visit.node.state, view.tables
        H = node.holding
        if not view.strategy.allows(visit.progress, PLACE_REGRASP):
            return
        off = tables.release(H.side, p, H.grasp)
        for b in SIDES:
            s = tables.reach(b, p)
            keep = np.flatnonzero(~((s.grasp == H.grasp) & (b == H.side)))
            if not len(keep):
                continue
            # the same hand goes from one grasp to the other; the other hand comes from home
            cost = tables.regrasp(b, p, H.grasp, keep) if b == H.side else off + tables.take(b, p)[keep]
            yield Fanout(g, cost, view.bounds.h_one(b, p, keep, visit.progress + 1), lambda k, c, s=s, keep=keep, b=b: Edge(
                self, visit, Visit(Node(p, OneHand(b, int(s.grasp[keep[k]])), Phase.READY), visit.progress + 1),
                c, token=PLACE_REGRASP))

    def _both_hands(self, view, visit, g):
        p = visit.node.state
        if not view.strategy.allows(visit.progress, BOTH_PLACE_REGRASP):
            return
        pairs = view.tables.pairs(p, changed_from=visit.node.holding)
        if pairs is not None:
            i, j, cost = pairs
            yield Fanout(g, cost, view.bounds.h_pair(p, i, j, visit.progress + 1), lambda k, c: Edge(
                self, visit, Visit(Node(p, TwoHands(int(i[k]), int(j[k])), Phase.READY), visit.progress + 1),
                c, token=BOTH_PLACE_REGRASP))

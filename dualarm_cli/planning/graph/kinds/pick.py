"""Pick: from the robot's initial posture the hand (or both hands) transits, approaches and closes on the object
where it lies at the start."""

from __future__ import annotations

import numpy as np

from ....io.robotfile import SIDES
from ..edges import Edge, EdgeKind, Fanout, Visit
from ..states import Node, OneHand, Phase, TwoHands


class Pick(EdgeKind):
    """The first edge of every plan: ``holdings`` are the picks tried (``right``, ``left``, ``both``)."""

    name = "pick"

    def __init__(self, holdings: tuple[str, ...]):
        self.holdings = holdings

    def fanouts(self, view, visit, g):
        tables, bounds = view.tables, view.bounds
        start = tables.start
        for name in self.holdings:
            if name in SIDES:
                s, take = tables.reach(name, start), tables.take(name, start)
                h = bounds.h_one(name, start, np.arange(len(s.grasp)), 0)
                yield Fanout(0.0, take, h, lambda k, c, s=s, name=name: Edge(
                    self, None, Visit(Node(start, OneHand(name, int(s.grasp[k])), Phase.READY), 0), c))
            else:
                pairs = tables.pairs(start)
                if pairs is not None:
                    i, j, cost = pairs
                    yield Fanout(0.0, cost, bounds.h_pair(start, i, j, 0), lambda k, c, i=i, j=j: Edge(
                        self, None, Visit(Node(start, TwoHands(int(i[k]), int(j[k])), Phase.READY), 0), c))

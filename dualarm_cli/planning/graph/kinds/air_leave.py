"""Air leave: at a pose of ``DP`` one of two hands lets go; a handover if it is the hand that held the object
before the other joined (:mod:`.air_join`), a ``leave`` after a two-handed carry."""

from __future__ import annotations

import numpy as np

from ....io.robotfile import SIDES
from ..edges import Edge, EdgeKind, Fanout, Visit
from ..states import AirPose, Node, Phase, TwoHands
from ..strategy import HANDOVER, LEAVE


class AirLeave(EdgeKind):
    """One of two hands lets go of the object at a pose of DP."""

    name = "air leave"

    def fanouts(self, view, visit, g):
        node, strategy, tables = visit.node, view.strategy, view.tables
        if not isinstance(node.state, AirPose) or not isinstance(node.holding, TwoHands):
            return
        if node.phase is Phase.JOINED:
            if not strategy.pending(visit.progress, HANDOVER):
                return
            leaving, progress, token = [s for s in SIDES if s != node.by], visit.progress, HANDOVER
        elif node.phase is Phase.ARRIVED:
            if not strategy.allows(visit.progress, LEAVE):
                return
            leaving, progress, token = list(SIDES), visit.progress + 1, LEAVE
        else:
            return
        if not view.one_hand_ok:
            return
        H, m = node.holding, node.state
        for side in leaving:
            keep = H.keep(SIDES[1 - SIDES.index(side)])
            cost = tables.release(side, m, H.arms()[side])
            h = view.bounds.h_one(keep.side, m, np.array([tables.row(keep.side, keep.grasp, m)]), progress)
            yield Fanout(g, np.array([cost]), h, lambda k, c, keep=keep: Edge(
                self, visit, Visit(Node(m, keep, Phase.READY), progress), c, token=token))

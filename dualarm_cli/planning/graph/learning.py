"""What the search learns from the motions that failed: the regions of key postures a failed stage condemns.

An edge's motion (docs/motion.md) releases at its source posture, carries, and takes at its
target. When a stage that ends at the target fails (the carry: ``transfer``, ``place``; the
taking hand's ``approach``, ``grasp``, ``handover``), every edge into a posture like that target
is dropped without planning; when a stage that starts at the source fails (``release``,
``retreat``, ``lift``), every edge out of a posture like the source is. Two postures are alike
(one region) when the object is in the same state (the same placement, the same pose of DP,
the start or the goal), the same arms hold it, and each holding arm's joints are within
``GraphParams.motion_region`` rad (the largest joint difference) of the failed posture's: the
same arm, the same goal posture region, nearly the same grasp. A ``transit`` (an arm going
home after it let go, or to a pre-grasp) is not attributed to either end: only its own edge is
dropped. Joint values in radians.
"""

from __future__ import annotations

import numpy as np

from .states import Node

ARRIVING = ("transfer", "place", "approach", "grasp", "handover")   # stages that end at the edge's target posture
LEAVING = ("release", "retreat", "lift")                            # stages that start at its source posture


def stage_kind(stage: str) -> str:
    """The segment kind a motion stage names (``"transfer of the left joints, a -> b"``: ``transfer``;
    ``"two-handed place, ..."``: ``place``)."""
    words = stage.replace("two-handed ", "", 1).split()
    return words[0].rstrip(",") if words else ""


class FailedRegions:
    """The key-posture regions condemned by failed motions; ``tolerance`` (rad) is a region's half-width per joint.

    ``postures(node)`` gives a key node's holding arms (side -> ``ArmPosture``); a node's ``state`` and
    ``holding.arms()`` say which region table it is looked up in.
    """

    def __init__(self, postures, tolerance: float):
        self.postures = postures
        self.tolerance = float(tolerance)
        self._into: dict[tuple, list[np.ndarray]] = {}    # (state, sides) -> the joints of targets that failed
        self._out_of: dict[tuple, list[np.ndarray]] = {}  # ... of sources that failed
        self.learned = 0          # regions marked

    @staticmethod
    def _key(node: Node) -> tuple:
        return node.state, tuple(sorted(node.holding.arms()))

    def _joints(self, node: Node) -> np.ndarray:
        arms = self.postures(node).arms
        return np.concatenate([np.asarray(arms[s].q, float) for s in sorted(arms)])

    def learn(self, before: Node, after: Node, stage: str) -> None:
        """Mark the region the failed ``stage`` of the edge ``before -> after`` condemns (if it names one)."""
        kind = stage_kind(stage)
        where, node = (self._into, after) if kind in ARRIVING else (self._out_of, before) if kind in LEAVING \
            else (None, None)
        if where is None or self.tolerance <= 0:
            return
        where.setdefault(self._key(node), []).append(self._joints(node))
        self.learned += 1

    def blocks(self, before: Node, after: Node) -> bool:
        """Whether ``before -> after`` leaves a condemned source region or enters a condemned target region."""
        for where, node in ((self._into, after), (self._out_of, before)):
            failed = where.get(self._key(node)) if where else None
            if failed and np.min(np.max(np.abs(np.asarray(failed) - self._joints(node)), axis=1)) <= self.tolerance:
                return True
        return False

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
dropped. The same holds for the motion into a pick posture from the robot's initial
configuration (``start``) and the release and retreat at a goal posture (``finish``): one that
fails condemns the pick (or goal) postures alike. Joint values in radians.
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
        # what failed -> (state, sides) -> the joints of the key postures it failed at: "into" (a stage ending at an
        # edge's target), "out_of" (starting at its source), "start" (the motion from the initial configuration into
        # a pick posture), "finish" (the release and retreat at a goal posture)
        self._failed: dict[str, dict[tuple, list[np.ndarray]]] = {"into": {}, "out_of": {}, "start": {}, "finish": {}}
        self.learned = 0          # regions marked

    @staticmethod
    def _key(node: Node) -> tuple:
        return node.state, tuple(sorted(node.holding.arms()))

    def _joints(self, node: Node) -> np.ndarray:
        arms = self.postures(node).arms
        return np.concatenate([np.asarray(arms[s].q, float) for s in sorted(arms)])

    def _mark(self, what: str, node: Node) -> None:
        if self.tolerance > 0:
            self._failed[what].setdefault(self._key(node), []).append(self._joints(node))
            self.learned += 1

    def _inside(self, what: str, node: Node) -> bool:
        table = self._failed[what]
        failed = table.get(self._key(node)) if table else None
        return bool(failed) and np.min(np.max(np.abs(np.asarray(failed) - self._joints(node)), axis=1)) <= self.tolerance

    def learn(self, before: Node, after: Node, stage: str) -> None:
        """Mark the region the failed ``stage`` of the edge ``before -> after`` condemns (if it names one)."""
        kind = stage_kind(stage)
        if kind in ARRIVING:
            self._mark("into", after)
        elif kind in LEAVING:
            self._mark("out_of", before)

    def blocks(self, before: Node, after: Node) -> bool:
        """Whether ``before -> after`` leaves a condemned source region or enters a condemned target region."""
        return self._inside("into", after) or self._inside("out_of", before)

    def learn_end(self, method: str, node: Node) -> None:
        """Mark the region of ``node`` whose ``method`` (``start``: the motion into the pick, ``finish``: the release
        at the goal) failed."""
        self._mark(method, node)

    def blocks_end(self, method: str, node: Node) -> bool:
        """Whether ``node``'s ``method`` lies in a region a failed one condemned."""
        return self._inside(method, node)

"""The edge kinds of the manipulation graph, one module each, and the kinds the search expands every node with.

- :mod:`.pick`: the robot takes the object at the start (one hand, or both);
- :mod:`.transfer`: the holding hands carry the object to the goal, a put-down placement, or a
  pose of ``DP`` (where a grasp change must follow);
- :mod:`.air_join`: the free hand takes the object at a ``DP`` pose (a handover, if the first
  hand then lets go; a ``join`` if both carry on);
- :mod:`.air_leave`: one of two hands lets go at a ``DP`` pose;
- :mod:`.rest_regrasp`: at a put-down the hand(s) let go and take the object again
  (``place-regrasp``, ``both-place-regrasp``);
- :mod:`.rest_join`, :mod:`.rest_leave`: a second hand takes the resting object, or one of two
  lets it go, the other keeping its grasp.

Each sees the graph only through :class:`~..edges.View`.
"""

from __future__ import annotations

from ..edges import EdgeKind
from .air_join import AirJoin
from .air_leave import AirLeave
from .rest_join import RestJoin
from .rest_leave import RestLeave
from .rest_regrasp import RestRegrasp
from .transfer import Transfer

EDGE_KINDS: tuple[EdgeKind, ...] = (Transfer(), AirJoin(), AirLeave(), RestRegrasp(), RestJoin(), RestLeave())
"""Every kind but the pick, in the order the search expands a node with them."""

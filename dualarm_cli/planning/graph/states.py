"""The typed states of the manipulation graph: where the object is, which hands hold it, and a node of both.

One concept a class (docs/graph.md):

- object states (:class:`ObjectState`): :class:`Start`, :class:`Goal`, :class:`TableRest` (the
  object put down on a fixture face) and :class:`AirPose` (a handover pose of ``DP``). Each is
  created once per query and compared by identity, so it is a cache key without a name;
  ``str()`` gives its label for messages;
- holding states (:class:`Holding`): :class:`OneHand` and :class:`TwoHands`, compared by value;
- :class:`Phase`: whether the object has just been carried into its state (``ARRIVED``: a grasp
  change or the goal comes next), is ready to be carried (``READY``: after the pick or a grasp
  change), or a second hand has just joined at a pose of ``DP`` (``JOINED``: the first may let
  go, which makes the change a handover, or both carry on);
- :class:`Node`: (object state, holding state, phase), the vertex of the search.

Poses ``T_world_object`` are (4, 4) in metres.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ...io.robotfile import SIDES


@dataclass(frozen=True, eq=False)
class ObjectState:
    """Where the object is: ``T_world_object`` (4, 4). ``resting``: it lies on the fixtures there.

    ``stage`` names the timing entry of the IK run there (``timing_s``) and, for the start and
    the goal, the state in messages (``str()``).
    """

    T_world_object: np.ndarray = field(repr=False)
    resting: ClassVar[bool] = True
    stage: ClassVar[str] = ""
    step: ClassVar[str] = ""

    def __str__(self) -> str:
        return self.stage

    def step_name(self, phase: Phase) -> str:
        """The name of a plan step at this state (docs/contract.md)."""
        return self.step

    def key_posture(self, holding: Holding) -> bool:
        """Whether the object held as ``holding`` here is a key posture of the plan (a step)."""
        return True

    def survivors(self, side: str, postures):
        """The grasps of ``side`` with a collision-free IK solution here (``postures``: the query's
        :class:`~.postures.Postures`; a :class:`~.postures.Survivors`)."""
        return postures.survivors(side, self)


@dataclass(frozen=True, eq=False)
class Start(ObjectState):
    """The object where it lies at the start of the query."""

    stage: ClassVar[str] = "start"
    step: ClassVar[str] = "pick"


@dataclass(frozen=True, eq=False)
class Goal(ObjectState):
    """The object at the goal of the query."""

    stage: ClassVar[str] = "goal"
    step: ClassVar[str] = "place"


@dataclass(frozen=True, eq=False)
class TableRest(ObjectState):
    """A put-down placement: rest ``rest`` of ``DP`` on fixture ``fixture``, placement ``index`` of the query."""

    index: int = 0
    rest: int = 0
    fixture: str = ""
    stage: ClassVar[str] = "table"

    def step_name(self, phase: Phase) -> str:
        return "regrasp_place" if phase is Phase.ARRIVED else "regrasp_pick"

    def __str__(self) -> str:
        return f"table placement {self.index} (rest {self.rest} on {self.fixture})"


@dataclass(frozen=True, eq=False)
class AirPose(ObjectState):
    """Handover pose ``index`` of ``DP``, in the air: reachability comes from DP's offline tables, not IK."""

    index: int = 0
    resting: ClassVar[bool] = False
    stage: ClassVar[str] = "dp"
    step: ClassVar[str] = "handover"

    def key_posture(self, holding: Holding) -> bool:
        return isinstance(holding, TwoHands)      # one hand only passes through the air

    def __str__(self) -> str:
        return f"DP pose {self.index}"

    def survivors(self, side: str, postures):
        return postures.dp_survivors(side, self.index)


class Holding:
    """Which hands hold the object with which grasps (indices into each hand's grasp set)."""

    def arms(self) -> dict[str, int]:
        """side -> grasp index, in ``SIDES`` order."""
        raise NotImplementedError

    @property
    def name(self) -> str:
        """``right``, ``left`` or ``both`` (the strategy of a plan without a grasp change)."""
        raise NotImplementedError


@dataclass(frozen=True)
class OneHand(Holding):
    """One hand ``side`` holds the object with grasp ``grasp``."""

    side: str
    grasp: int

    def arms(self) -> dict[str, int]:
        return {self.side: self.grasp}

    @property
    def name(self) -> str:
        return self.side

    @property
    def other(self) -> str:
        return SIDES[1 - SIDES.index(self.side)]


@dataclass(frozen=True)
class TwoHands(Holding):
    """Both hands hold the object: right grasp ``right``, left grasp ``left``."""

    right: int
    left: int

    def arms(self) -> dict[str, int]:
        return {"right": self.right, "left": self.left}

    @property
    def name(self) -> str:
        return "both"

    def keep(self, side: str) -> OneHand:
        """The one-hand holding left when the other hand lets go."""
        return OneHand(side, self.right if side == "right" else self.left)

    @staticmethod
    def of(one: OneHand, grasp: int) -> TwoHands:
        """``one`` plus the other hand with ``grasp``."""
        return TwoHands(one.grasp, grasp) if one.side == "right" else TwoHands(grasp, one.grasp)


class Phase(enum.Enum):
    """Where a node stands in the alternation of carrying and changing grasps."""

    READY = "ready"        # picked, or a grasp change done: a transfer comes next
    ARRIVED = "arrived"    # just carried here: a grasp change (or the end, at the goal) comes next
    JOINED = "joined"      # a second hand just took the object at a pose of DP


@dataclass(frozen=True)
class Node:
    """A vertex of the manipulation graph: the object at ``state``, held as ``holding``, in ``phase``.

    ``by``: in phase ``JOINED``, the hand that has just joined.
    """

    state: ObjectState
    holding: Holding
    phase: Phase
    by: str = ""

    @property
    def is_key(self) -> bool:
        """A key posture of the plan: the pick, the place, both postures of a put-down, a two-hand air posture."""
        return self.state.key_posture(self.holding)

    @property
    def step_name(self) -> str:
        """The step's name in the plan (docs/contract.md)."""
        return self.state.step_name(self.phase)

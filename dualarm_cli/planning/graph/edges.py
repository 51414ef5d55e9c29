"""What every edge kind of the manipulation graph shares: the search state, the edge, its batch, its interface.

An edge kind (one module of :mod:`.kinds` each) answers, for a node of the search (a
:class:`Visit`), which edges leave it, as :class:`Fanout` batches whose edges come out
cheapest first (so a node with a thousand successors costs the search one heap entry, not a
thousand). It sees the graph only through a :class:`View`: the query's :class:`TableView`
(what the robot reaches and what each move costs, :mod:`.tables`), its :class:`BoundView`
(A*'s lower bounds of what a plan still needs, :mod:`.bounds`) and the :class:`Strategy`, as
MoveIt Task Constructor's stages see only an ``InterfaceState``. A new kind of grasp change
is a new module of :mod:`.kinds` and an entry of its ``EDGE_KINDS``.

Weights are durations in seconds (:mod:`.costs`). Arrays ``(K,)`` run over the candidate
edges of one fanout; grasps are indices into a hand's grasp set, joint values ``(7,)`` rad.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Iterator, NamedTuple, Protocol

import numpy as np

from .postures import Survivors
from .states import AirPose, Goal, Holding, Node, ObjectState, OneHand, Phase, Start, TableRest, TwoHands
from .strategy import Strategy


@dataclass(frozen=True)
class Visit:
    """A search state: ``node`` after ``progress`` grasp changes (or tokens of a forced sequence)."""

    node: Node
    progress: int


@dataclass(frozen=True)
class Edge:
    """One edge the search takes: ``kind`` from ``source`` (None: the robot's initial posture) to ``target``.

    ``cost`` (s) is its estimated duration; ``finish`` (s) the part of it no motion edge plans
    (the release at the goal); ``token`` the grasp change it makes (None for none).
    """

    kind: EdgeKind
    source: Visit | None
    target: Visit
    cost: float
    finish: float = 0.0
    token: str | None = None


class Fanout:
    """Edges of one kind out of one visit, cheapest first: ``costs`` ``(K,)`` plus lower bounds ``h`` ``(K,)``.

    ``build(k)`` makes edge ``k`` (an index into ``costs``) only when the search reaches it.
    """

    __slots__ = ("g", "order", "f", "at", "build", "costs")

    def __init__(self, g: float, costs: np.ndarray, h: np.ndarray, build: Callable[[int, float], Edge | None]):
        self.g = g
        self.costs = np.asarray(costs, dtype=float)
        f = self.costs + h
        self.order = np.argsort(f, kind="stable")
        self.f = g + f[self.order]
        self.at = 0
        self.build = build

    def __len__(self) -> int:
        return len(self.order)

    def next_f(self) -> float:
        return float(self.f[self.at])

    def take(self) -> Edge | None:
        k = int(self.order[self.at])
        self.at += 1
        return self.build(k, float(self.costs[k]))

    @property
    def exhausted(self) -> bool:
        return self.at >= len(self.order)


class TableView(Protocol):
    """What the edge kinds read of the query's tables (:class:`~.tables.Tables`); times in s."""

    start: Start
    goal: Goal

    def reach(self, side: str, state: ObjectState) -> Survivors: ...
    def row(self, side: str, grasp: int, state: ObjectState) -> int | None: ...
    def take(self, side: str, state: ObjectState) -> np.ndarray: ...
    def release(self, side: str, state: ObjectState, grasp: int) -> float: ...
    def release_all(self, H: Holding, state: ObjectState) -> float: ...
    def regrasp(self, side: str, state: ObjectState, grasp: int, rows: np.ndarray) -> np.ndarray: ...
    def carry(self, H: Holding, a: ObjectState, b: ObjectState) -> float | None: ...
    def carry_to_air(self, H: Holding, source: ObjectState): ...
    def free_with(self, H: OneHand, grasps: np.ndarray) -> np.ndarray: ...
    def pairs(self, state: ObjectState, changed_from: TwoHands | None = None): ...
    def air(self, m: int) -> AirPose: ...
    def placements(self, two_hands: bool = False) -> tuple[TableRest, ...]: ...


class BoundView(Protocol):
    """What the edge kinds read of A*'s lower bounds (:class:`~.bounds.Bounds`): ``(K,)`` s, admissible."""

    def h_one(self, side: str, state: ObjectState, rows: np.ndarray, progress: int) -> np.ndarray: ...
    def h_pair(self, state: ObjectState, i: np.ndarray, j: np.ndarray, progress: int) -> np.ndarray: ...
    def h_join(self, H: OneHand, state: ObjectState, grasps: np.ndarray, progress: int) -> np.ndarray: ...
    def h_air(self, H: Holding, poses: np.ndarray, q_there: np.ndarray, release: np.ndarray,
              progress: int) -> np.ndarray: ...
    def h_table(self, H: Holding, state: ObjectState, progress: int, arrived: bool = False) -> float: ...


class View(NamedTuple):
    """The edge kinds' whole view of one query's graph.

    ``one_hand_ok``: one arm may carry the object (within its payload); ``defer``: hand the
    search fanouts computed late (the put-downs, when their stand-in entry comes up).
    """

    strategy: Strategy
    tables: TableView
    bounds: BoundView
    one_hand_ok: bool
    defer: Callable[[Iterable[Fanout]], None]


class EdgeKind:
    """A kind of edge; :meth:`fanouts` yields the batches of edges it has out of ``visit``.

    ``checks_target``: the search runs the lazy feasibility test of the target posture
    (collision, two-handed hold) when it takes an edge of this kind.
    """

    name = ""
    checks_target = True

    def fanouts(self, view: View, visit: Visit, g: float) -> Iterator[Fanout]:
        raise NotImplementedError

    def superseded(self, view: View, edge: Edge, closed) -> bool:
        """Whether every way on from the edge's target leads into visits the search has ``closed`` (reached at
        their least cost): then taking the edge cannot improve the plan, as if its target were closed."""
        return False


def at_rest(visit: Visit) -> bool:
    """Whether ``visit`` has just carried the object to a put-down placement (a grasp change there comes next)."""
    node = visit.node
    return node.phase is Phase.ARRIVED and isinstance(node.state, TableRest)

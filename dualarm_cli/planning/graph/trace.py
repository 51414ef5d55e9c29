"""A record of what one manipulation-graph search evaluated, for ``dualarm show --graph`` (docs/view.md).

The search (:class:`~.search.ManipulationGraph`) calls a :class:`SearchTrace` only when it is given one: each edge
taken for the first time with its outcome, each motion planned between key postures (along A*'s path, LazySP), and
the plan found. Nodes are kept as :class:`TraceNode` records (plain values), so the trace outlives the search.
"""

from __future__ import annotations

from typing import NamedTuple

from .states import AirPose, Node, TableRest

# outcomes of an edge the search took for the first time
CLOSED = "closed"                  # its target was reached (at its least cost so far)
POSTURE_FAILED = "posture_failed"  # the lazy check of a two-handed posture (collision, hold) failed
MOTION_FAILED = "motion_failed"    # the motion into its target failed (or lies where an earlier failure condemned)
REQUEUED = "requeued"              # its planned motion cost more than the estimate: queued again at that cost
OUTCOMES = (CLOSED, POSTURE_FAILED, MOTION_FAILED, REQUEUED)


class TraceNode(NamedTuple):
    """A node of the graph as drawn: ``stage`` (``start``, ``goal``, ``table``, ``dp``), ``index`` (the table
    placement's or DP pose's, else 0), ``holding`` (``right``, ``left``, ``both``), ``grasps`` (side -> grasp index),
    ``phase`` (``ready``, ``arrived``, ``joined``) and whether it is a key posture (a step of a plan)."""

    stage: str
    index: int
    holding: str
    grasps: tuple[tuple[str, int], ...]
    phase: str
    key: bool

    @property
    def label(self) -> str:
        where = self.stage if self.stage in ("start", "goal") else f"{self.stage} {self.index}"
        return f"{self.holding} at {where}"


class TraceEdge(NamedTuple):
    """An edge the search evaluated: ``kind`` (the edge kind's name) from ``source`` (None: the robot's initial
    posture) to ``target``, its estimated ``cost`` (s), the ``outcome`` and the search run (A*) it belongs to."""

    kind: str
    source: TraceNode | None
    target: TraceNode
    cost: float
    outcome: str
    run: int


class TraceMotion(NamedTuple):
    """A motion between two key postures the search had planned: ``ok`` False when it failed."""

    source: TraceNode
    target: TraceNode
    ok: bool
    duration: float | None


def trace_node(node: Node) -> TraceNode:
    """The plain record of a graph node."""
    state = node.state
    index = state.index if isinstance(state, (TableRest, AirPose)) else 0
    return TraceNode(state.stage, int(index), node.holding.name, tuple(sorted(node.holding.arms().items())),
                     node.phase.value, bool(node.is_key))


class SearchTrace:
    """What a search evaluated, in order: ``edges``, ``motions``, the nodes with no edge out within the strategy
    (``stopped``: where partial plans ended), the plan's ``path`` and its key nodes ``plan`` (empty: none)."""

    def __init__(self):
        self.edges: list[TraceEdge] = []
        self.motions: list[TraceMotion] = []
        self.plan: list[TraceNode] = []
        self.path: list[TraceNode] = []
        self.stopped: list[TraceNode] = []
        self.runs = 0

    def search_started(self) -> None:
        self.runs += 1

    def edge(self, edge, outcome: str) -> None:
        """An edge (:class:`~.edges.Edge`) taken for the first time and what became of it."""
        source = None if edge.source is None else trace_node(edge.source.node)
        self.edges.append(TraceEdge(type(edge.kind).__name__, source, trace_node(edge.target.node), float(edge.cost),
                                    outcome, self.runs))

    def motion(self, before: Node, after: Node, planned) -> None:
        """The motion between key nodes ``before`` and ``after`` (None: it failed)."""
        self.motions.append(TraceMotion(trace_node(before), trace_node(after), planned is not None,
                                        None if planned is None else float(planned.duration)))

    def found(self, visits) -> None:
        """The plan's path (the search's visits, in order)."""
        self.path = [trace_node(v.node) for v in visits]
        self.plan = [n for n in self.path if n.key]

"""The edge motions: the motion layer's plans of the edges the search takes, each planned once per query.

Between two consecutive key postures of a path the motion planner plans one motion
(``edge(before, after, contact)``, docs/motion.md); the plan's first posture is reached from
the robot's initial configuration (``start(q_initial, first, contact)``) and the plan ends with
the release and retreat from its last (``finish(last, contact)``). ``contact`` is the goal
candidate's contact model (the sink allowance near rests). A motion that fails is remembered
as failed and its reason kept in the notes, so the search drops that edge or posture.
"""

from __future__ import annotations

import numpy as np

from ...errors import NoSolution
from ...params import ContactParams
from .postures import KeyPosture
from .states import Node
from .tables import Tables


class EdgeMotions:
    """The motions of one query planned by ``planner`` (None: no motions, estimated durations only).

    ``q_initial`` (nq,) rad: the robot's configuration before the plan. The planner's ``start``
    and ``finish`` are used when it has them (the tests' doubles may plan edges only).
    """

    def __init__(self, planner, tables: Tables, contact: ContactParams, q_initial: np.ndarray, notes: dict[str, str]):
        self.planner = planner
        self.tables = tables
        self.contact = contact
        self.q_initial = q_initial
        self.notes = notes
        self.edges: dict[tuple[Node, Node], object] = {}    # None: failed
        self.finishes: dict[Node, object] = {}   # goal posture -> its release and retreat (False: failed)
        self.starts: dict[Node, object] = {}     # pick posture -> the motion into it from q_initial (False: failed)
        self._key_postures: dict[Node, KeyPosture] = {}

    def key_posture(self, node: Node) -> KeyPosture:
        """The plan step of a key node (one record per node: the motion planner and the result share it)."""
        if node not in self._key_postures:
            self._key_postures[node] = KeyPosture(node.step_name, node.state.T_world_object,
                                                  self.tables.arm_postures(node.holding, node.state),
                                                  resting=node.state.resting)
        return self._key_postures[node]

    def edge(self, before: Node, after: Node):
        """The motion between two key nodes, planned once (None: it failed, the reason kept in the notes)."""
        key = (before, after)
        if key not in self.edges:
            try:
                self.edges[key] = self.planner.edge(self.key_posture(before), self.key_posture(after), self.contact)
            except NoSolution as exc:
                self.edges[key] = None
                self.notes["motion"] = f"motion: {exc.reason}"
        return self.edges[key]

    def start(self, node: Node):
        """The motion into the pick posture ``node`` from ``q_initial``, planned once when the planner has ``start``
        (False: it failed, so the search drops every edge into that posture; None: not planned here)."""
        return self._end("start", self.starts, node,
                         lambda posture: self.planner.start(self.q_initial, posture, self.contact))

    def finish(self, node: Node):
        """The release and retreat from the goal posture ``node``, planned once when the planner has ``finish``
        (False: it failed; None: not planned here)."""
        return self._end("finish", self.finishes, node, lambda posture: self.planner.finish(posture, self.contact))

    def _end(self, method: str, done: dict, node: Node, plan):
        if not hasattr(self.planner, method):
            return None
        if node not in done:
            try:
                done[node] = plan(self.key_posture(node))
            except NoSolution as exc:
                done[node] = False
                self.notes[method] = f"motion: {exc.reason}"
        return done[node]

    def ends_failed(self, node: Node) -> bool:
        """Whether ``node`` is a goal posture whose release failed or a pick posture the robot could not reach."""
        return self.finishes.get(node, True) is False or self.starts.get(node, True) is False

"""The lazy feasibility checks of the search: a two-handed posture, run when the search first takes an edge into it.

The collision check of the whole robot with both hands on the object (fixtures, the object
itself), and for an object heavier than one arm's payload the static equilibrium between the
two grasps with each hand within its payload (:mod:`~dualarm_cli.planning.holds`). One-hand
postures were checked when their grasps were filtered (:mod:`.postures`).
"""

from __future__ import annotations

import numpy as np

from ...params import GraphParams
from ...poses import transform_points
from ..holds import pad_contacts, two_hand_hold
from .states import Node, ObjectState, TwoHands
from .tables import Tables


class PostureChecks:
    """The two-handed postures of one query, each checked once; ``notes`` takes why checks gave up or failed.

    ``mass`` (kg) of the object, ``payload`` (kg) of each arm; ``heavy``: over one arm's payload; ``opening``
    (m): how much wider than its grasp a hand opens to take or leave the object (the motion layer's finger margin).
    """

    def __init__(self, tables: Tables, params: GraphParams, mass: float, payload: float, notes: dict[str, str],
                 opening: float = 0.0):
        self.tables = tables
        self.postures = tables.postures
        self.params = params
        self.mass, self.payload = mass, payload
        self.heavy = mass > payload
        self.notes = notes
        self.opening = opening
        self.failed = 0
        self._ok: dict[tuple[ObjectState, TwoHands], bool] = {}

    def posture_ok(self, node: Node) -> bool:
        """The two-handed posture of ``node``: collision-free (both arms, fixtures, the object), and for an object
        heavier than one arm's payload, held in static equilibrium with each hand within its payload."""
        H, state = node.holding, node.state
        if not isinstance(H, TwoHands):
            return True
        key = (state, H)
        if key in self._ok:
            return self._ok[key]
        if self.failed >= self.params.max_posture_checks:
            self.notes["checks"] = f"gave up after {self.failed} colliding or unbalanced two-handed postures"
            return False
        arms = self.tables.arm_postures(H, state)
        ok = not self.postures.posture_collides(arms, state.T_world_object, object_fixtures=not state.resting,
                                                opening=self.opening)
        if ok and self.heavy:
            ok = self.holds(H, state)
            if not ok:
                self.notes["hold"] = ("two-handed holds: some pairs cannot hold the object in equilibrium with each "
                                      f"hand within its {self.payload:g} kg payload")
        self.failed += not ok
        self._ok[key] = ok
        return ok

    def holds(self, H: TwoHands, state: ObjectState) -> bool:
        """The object at ``state`` in equilibrium between the two grasps of ``H``, each arm within its payload."""
        T = state.T_world_object
        points, normals = [], []
        for side, g in H.arms().items():
            grasps = self.postures.grasps[side]
            p, n = pad_contacts(T, grasps.T_object_tool[g], grasps.contacts[g],
                                self.postures.robot.spec.arms[side].gripper.closing_axis)
            points.append(p)
            normals.append(n)
        com = transform_points(T, self.postures.mesh.com[None])[0]
        return two_hand_hold(np.array(points), np.array(normals), com, self.mass, (self.payload, self.payload),
                             self.postures.search.pad_friction, force_cap=self.params.hold_force_cap).feasible

"""The object held by two grasps: its static equilibrium, and each hand's share of its weight.

A grasp of a parallel-jaw hand touches the object at its two pad contact centres
(``GraspSet.contacts``, object frame), pressing along the closing axis: the ``+closing``
pad pushes towards ``-closing`` and the other towards ``+closing``. Each contact is a
Coulomb point contact (linearised friction cone, :func:`~dualarm_cli.geometry.support.friction_pyramid`).
The two hands hold the object when contact forces inside the cones balance gravity's
force and torque about the centre of mass, with

- each hand lifting at most its arm's payload: the upward (world +z) part of the sum of its
  two pad forces at most ``payload_kg`` times g;
- a bounded squeeze: the total normal force at most ``force_cap`` weights.

The linear program is the resting test's
(:func:`~dualarm_cli.geometry.support.equilibrium_lp`, scipy HiGHS, maximising the smallest
cone coefficient) with a row per hand for its payload. World frame, metres, kilograms.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..geometry.support import STANDARD_GRAVITY, equilibrium_lp, friction_pyramid
from ..params import FRICTION_CONE_EDGES


class HoldEquilibrium(NamedTuple):
    """``feasible``; ``share`` ``(2,)`` kg each hand lifts (in the order given); ``forces`` ``(2, 2, 3)`` N per pad."""

    feasible: bool
    share: np.ndarray
    forces: np.ndarray


def pad_contacts(T_world_object: np.ndarray, T_object_tool: np.ndarray, contacts_object: np.ndarray,
                 closing_axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World pad contact points ``(2, 3)`` and their normals into the object ``(2, 3)`` (``+closing`` pad first)."""
    points = contacts_object @ T_world_object[:3, :3].T + T_world_object[:3, 3]
    closing = T_world_object[:3, :3] @ T_object_tool[:3, :3] @ np.asarray(closing_axis, dtype=float)
    return points, np.stack([-closing, closing])


def two_hand_hold(points: np.ndarray, normals: np.ndarray, com: np.ndarray, mass: float,
                  payload_kg: tuple[float, float], mu: float, edges: int = FRICTION_CONE_EDGES,
                  force_cap: float = 4.0) -> HoldEquilibrium:
    """Static equilibrium of a body (``mass`` kg, centre of mass ``com`` (3,)) held by two hands.

    ``points`` and ``normals`` ``(2, 2, 3)``: per hand its two pad contacts and their
    normals into the body; ``payload_kg`` what each hand's arm may lift; gravity -z.
    The linear program is :func:`~dualarm_cli.geometry.support.equilibrium_lp`, with one
    row per hand bounding its lift.
    """
    points = np.asarray(points, dtype=float).reshape(4, 3)
    generators = friction_pyramid(np.asarray(normals, dtype=float).reshape(4, 3), mu, edges).reshape(-1, 3)
    n = len(generators)
    arms = np.repeat(points - np.asarray(com, dtype=float), edges, axis=0)
    hand = np.repeat([0, 1], 2 * edges)
    lift = np.zeros((2, n + 1))
    for h in (0, 1):
        lift[h, :n] = np.where(hand == h, generators[:, 2], 0.0)
    x = equilibrium_lp(generators, arms, np.array([0.0, 0.0, 1.0]), force_cap, lift,
                       np.asarray(payload_kg, dtype=float) / mass)
    if x is None:
        return HoldEquilibrium(False, np.full(2, np.nan), np.zeros((2, 2, 3)))
    weight = mass * STANDARD_GRAVITY
    forces = (x[:n, None] * generators).reshape(2, 2, edges, 3).sum(axis=2) * weight
    return HoldEquilibrium(True, forces[:, :, 2].sum(axis=1) / STANDARD_GRAVITY, forces)

"""A placement released at rest in MuJoCo: does the part stay where the planner put it?

The cell of :func:`.world.build_rest_world` (the fixtures as static convex pieces, the part a free body of its
coacd pieces, ``dualarm simulate``'s contacts and solver: 1 ms steps, noslip), the part released with zero velocity
at its pose, stepped for ``seconds``; the answer is how far its centre of mass moved and how far it turned.
Used by tests/test_place_settle.py and bench/place_settle.py.
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..poses import rotation_angle
from .settings import SimParams
from .shapes import quat_wxyz
from .world import PART, build_rest_world


class Settled(NamedTuple):
    """Where a released part went: its centre of mass moved ``mm``, it turned ``deg``, after ``seconds``."""

    mm: float
    deg: float
    seconds: float


def settle(fixtures, part_mesh, mass: float, com: np.ndarray, T_world_object: np.ndarray, friction: float = 0.5,
           seconds: float = 1.0, sim: SimParams = SimParams()) -> Settled:
    """Release the part (``part_mesh`` in its frame, ``mass`` kg, ``com`` (3,) in its frame) at rest at
    ``T_world_object`` (4, 4) among ``fixtures`` ((name, trimesh, T_world_fixture)) with Coulomb ``friction``."""
    import mujoco

    world = build_rest_world(fixtures, part_mesh, mass, com, replace(sim, friction=float(friction)))
    model = world.model
    data = mujoco.MjData(model)
    adr = model.jnt_qposadr[model.joint(PART).id]
    data.qpos[adr:adr + 3] = T_world_object[:3, 3]
    data.qpos[adr + 3:adr + 7] = quat_wxyz(T_world_object[:3, :3])
    mujoco.mj_forward(model, data)
    body = model.body(PART).id
    com_start, R_start = data.xipos[body].copy(), data.xmat[body].reshape(3, 3).copy()
    steps = int(round(seconds / model.opt.timestep))
    mujoco.mj_step(model, data, nstep=steps)
    moved = 1000.0 * float(np.linalg.norm(data.xipos[body] - com_start))
    turned = float(np.degrees(rotation_angle(R_start.T @ data.xmat[body].reshape(3, 3))))
    return Settled(moved, turned, steps * float(model.opt.timestep))

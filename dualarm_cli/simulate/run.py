"""One replay of a plan in MuJoCo: build the cell for a run's parameters, servo the robot along the reference from
the plan's first row with the part at the plan's start, step to the last row and ``settle`` seconds more, measure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.robotfile import SIDES
from ..poses import rotation_angle
from .controller import Controller
from .monitor import Monitor
from .plan_input import Replay
from .settings import SimParams
from .shapes import quat_wxyz
from .world import PART, World, build_world, robot_dofs


@dataclass
class Outcome:
    """A run's measurements (see :mod:`.report` for their JSON)."""

    name: str
    params: SimParams
    monitor: Monitor
    final_mm: float
    final_deg: float
    simulated_s: float
    world: World
    frames: list


def replay_once(replay: Replay, reference, levels, part_mesh, name: str, sim: SimParams,
                frame_times: tuple[float, ...] = ()) -> Outcome:
    """Simulate one run along ``reference`` (the plan's :class:`~.reference.Reference` or an export's
    :class:`~.exported.ExportReference`) with the hands' squeeze ``levels(t)``; ``frame_times`` (s) get an offscreen
    picture each (see :mod:`.filmstrip`)."""
    import mujoco

    plan = replay.plan
    world = build_world(replay.robot, plan.fixtures, part_mesh, plan.object.mass, plan.object.com, sim)
    model = world.model
    data = mujoco.MjData(model)
    qadr, dofadr = robot_dofs(model, replay.robot.joint_names())
    data.qpos[qadr] = reference.at(reference.t[0])[0]
    part_joint = model.joint(PART)
    adr = model.jnt_qposadr[part_joint.id]
    data.qpos[adr:adr + 3] = plan.T_world_start[:3, 3]
    data.qpos[adr + 3:adr + 7] = quat_wxyz(plan.T_world_start[:3, :3])
    mujoco.mj_forward(model, data)
    segments = plan.motion.segments
    controller = Controller(model, replay.robot, reference, levels, qadr, dofadr, sim)
    monitor = _monitor(model, world, sim.drop_distance)
    limits = np.abs(model.actuator_forcerange[:, 1])
    gain, bias_q, bias_v = model.actuator_gainprm[:, 0], model.actuator_biasprm[:, 1], model.actuator_biasprm[:, 2]
    end = float(reference.t[-1]) + sim.settle
    steps = int(np.ceil((end - reference.t[0]) / sim.timestep))
    data.time = float(reference.t[0])
    frames, pending = [], sorted(frame_times)
    renderer = _renderer(model) if pending else None
    for _ in range(steps):
        controller.command(data.time, data.ctrl)
        mujoco.mj_step(model, data)
        demanded = gain * data.ctrl + bias_q * data.qpos[qadr] + bias_v * data.qvel[dofadr]
        demanded = np.stack([demanded, demanded + data.qfrc_gravcomp[dofadr]])   # servo, and with the weight
        seg = segments[reference.segment_at(data.time)]
        holding = seg.holding if data.time <= reference.t[-1] else {}
        carried = bool(holding) and seg.kind not in ("lift", "place")
        monitor.observe(data, data.time, controller.grip, holding, carried, controller.ref_data, demanded, limits,
                        sim.timestep)
        while pending and data.time >= pending[0]:
            frames.append((pending.pop(0), seg.kind, _render(renderer, data)))
    T_goal = plan.T_world_goal
    body = model.body(PART).id
    final_mm = 1000.0 * float(np.linalg.norm(data.xpos[body] - T_goal[:3, 3]))
    final_deg = float(np.degrees(rotation_angle(T_goal[:3, :3].T @ data.xmat[body].reshape(3, 3))))
    return Outcome(name=name, params=sim, monitor=monitor, final_mm=final_mm, final_deg=final_deg,
                   simulated_s=steps * sim.timestep, world=world, frames=frames)


def _monitor(model, world: World, drop_distance: float) -> Monitor:
    import mujoco

    kind = np.zeros(model.ngeom, int)
    finger = np.full(model.ngeom, -1)
    fixtures, part = set(world.fixture_geoms), set(world.part_geoms)
    finger_bodies = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b): i
                     for i, side in enumerate(SIDES) for b in world.robot.finger_bodies[side]}
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        kind[g] = 1 if name in fixtures else 2 if name in part else 0
        finger[g] = finger_bodies.get(int(model.geom_bodyid[g]), -1)
    sites = {side: model.site(world.robot.tool_sites[side]).id for side in SIDES}
    return Monitor(model=model, geom_kind=kind, geom_finger=finger,
                   tool_sites=sites, part_body=model.body(PART).id, drop_distance=drop_distance)


def _renderer(model):
    from .filmstrip import renderer

    return renderer(model)


def _render(renderer, data):
    from .filmstrip import render_frame

    return render_frame(renderer, data)

"""The joint servos: what the replay commands at each step.

Every joint of the plan gets a MuJoCo actuator ``kp ctrl - kp q - kv qd`` clamped to its force range (the
URDF's effort limit for arm joints, the grip force for fingers); the implicit integrator treats its damping
implicitly. An arm joint's ``ctrl`` is ``q_ref + (kv qd_ref + tau_ff) / kp``, so that the actuator's force is
``kp (q_ref - q) + kv (qd_ref - qd) + tau_ff``: position and velocity servos plus the inverse-dynamics
feed-forward ``tau_ff`` (MuJoCo's ``mj_inverse`` at the reference position, velocity and acceleration, on a copy of
the model without contacts or constraints: mass matrix and Coriolis terms of the robot; its gravity is
compensated by the bodies' ``gravcomp``, see :mod:`.robot_model`; not the payload, which the servo carries).
Fingers are position servos only: the reference's finger values, minus ``squeeze`` of jaw width times each hand's
grip level, so a holding hand presses with its grip force. Replaying the plan, the level is the plan's
(:func:`plan_grip_levels`: ramped in over the segment where a hand closes, out over the one where it opens);
replaying an export, the export's gripper commands' (:meth:`.exported.ExportReference.grip_levels`).
"""

from __future__ import annotations

import copy
from typing import Callable

import numpy as np

from ..io.robotfile import SIDES
from ..robot.model import Robot
from .reference import Reference
from .settings import SimParams


def add_servos(spec, robot: Robot, sim: SimParams) -> None:
    """One actuator per non-fixed joint, named as the joint, before the spec is compiled."""
    import mujoco

    fingers = {n for side in SIDES for n in robot.spec.arms[side].gripper.finger_joints}
    effort = np.asarray(robot.model.effortLimit, float)
    for index, name in enumerate(robot.joint_names()):
        finger = name in fingers
        kp, kv = (sim.finger_kp, sim.finger_kv) if finger else (sim.kp, sim.kv)
        limit = sim.grip_force if finger else float(effort[index])
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[kp] + [0] * 9,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE, biasprm=[0, -kp, -kv] + [0] * 7,
                          forcelimited=True, forcerange=[-limit, limit])


def grip_level(kind: str, arms, holding, side: str, fraction: float) -> float:
    """How much of the squeeze the ``side`` hand's fingers get in a segment (0 open to the plan, 1 squeezing) at
    ``fraction`` (0..1) of it: 1 while it holds, ramping up where it closes (``grasp``, ``handover``), down where
    it opens (``release``)."""
    if side in holding:
        return 1.0
    if side in arms and kind in ("grasp", "handover"):
        return fraction
    if side in arms and kind == "release":
        return 1.0 - fraction
    return 0.0


def plan_grip_levels(reference: Reference, segments, t: float) -> dict[str, float]:
    """Each hand's squeeze level at ``t`` as the plan's ``segments`` move the grippers (:func:`grip_level`)."""
    seg = segments[reference.segment_at(t)]
    span = max(float(seg.t[-1] - seg.t[0]), 1e-9)
    fraction = float(np.clip((t - seg.t[0]) / span, 0.0, 1.0)) if t <= reference.t[-1] else 1.0
    return {side: grip_level(seg.kind, seg.arms, seg.holding, side, fraction) for side in SIDES}


class Controller:
    """Computes ``ctrl`` from the reference at a time (``reference.at``) and the hands' squeeze (``levels(t)``);
    keeps the reference model's data for the tool targets."""

    def __init__(self, model, robot: Robot, reference, levels: Callable[[float], dict], qadr, dofadr,
                 sim: SimParams):
        import mujoco

        self.model, self.reference, self.levels, self.sim = model, reference, levels, sim
        self.ref_model = copy.copy(model)
        self.ref_model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        self.ref_data = mujoco.MjData(self.ref_model)
        self.qadr, self.dofadr = qadr, dofadr
        names = robot.joint_names()
        self.fingers = {side: np.array([names.index(n) for n in robot.spec.arms[side].gripper.finger_joints])
                        for side in SIDES}
        self.per_width = {side: robot.spec.arms[side].gripper.finger_per_width for side in SIDES}
        self.is_arm = np.ones(len(names), bool)
        for idx in self.fingers.values():
            self.is_arm[idx] = False
        self.kp = np.where(self.is_arm, sim.kp, sim.finger_kp)
        self.kv = np.where(self.is_arm, sim.kv, sim.finger_kv)
        self.grip = {side: 0.0 for side in SIDES}

    def command(self, t: float, ctrl: np.ndarray) -> None:
        """Fill ``ctrl`` (one per plan joint, the actuators' order) for time ``t``; updates ``self.grip``."""
        import mujoco

        q_ref, qd_ref, qdd_ref = self.reference.at(t)
        d = self.ref_data
        d.qpos[self.qadr], d.qvel[self.dofadr], d.qacc[self.dofadr] = q_ref, qd_ref, qdd_ref
        mujoco.mj_inverse(self.ref_model, d)
        tau_ff = d.qfrc_inverse[self.dofadr]
        target = q_ref.copy()
        for side, level in self.levels(t).items():
            self.grip[side] = level
            target[self.fingers[side]] -= self.per_width[side] * self.sim.squeeze * level
        ff = np.where(self.is_arm, (self.kv * qd_ref + tau_ff) / self.kp, 0.0)
        ctrl[:] = target + ff

"""The physics replay's parameters: the robot description's ``[simulate]`` table (docs/contract.md), its defaults,
and the perturbations of one ensemble run."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.tomlfile import read_toml_file


@dataclass(frozen=True)
class SimParams:
    """Gains, grip and contact settings of one replay (SI units).

    Arm joints: a servo ``kp (q_ref - q) + kv (qd_ref - qd) + tau_ff`` (N m/rad, N m s/rad) clamped to the URDF's
    effort limit, ``armature`` the reflected rotor inertia (kg m^2). Fingers: a position servo of ``finger_kp``
    (N/m), ``finger_kv`` (N s/m) clamped to ``grip_force`` (N per finger); while a hand holds, its fingers are
    commanded ``squeeze`` (m) past the jaw width, so they press with the grip force. Contacts: Coulomb
    ``friction`` (None: the plan's contact_params), torsional friction of a pad patch of ``patch_radius`` (m),
    ``solref`` time constant (s), the constraint impedance from ``impedance_min`` (touching) to ``impedance_max``
    (1 mm deep; MuJoCo's ``solimp``, in (0, 1): the share of a contact's force that is enforced rather than
    regularized), ``noslip_iterations``; ``timestep`` (s); ``settle`` (s) simulated after the last
    row before the part's final pose is measured; ``drop_distance`` (m) of the part from the holding hand's
    grip that counts as a drop.
    """

    kp: float = 1000.0
    kv: float = 60.0
    armature: float = 0.05
    finger_kp: float = 20000.0
    finger_kv: float = 100.0
    finger_armature: float = 0.1
    grip_force: float = 35.0
    squeeze: float = 0.005
    friction: float | None = None
    patch_radius: float = 0.005
    solref: float = 0.004
    impedance_min: float = 0.99
    impedance_max: float = 0.999
    noslip_iterations: int = 5
    timestep: float = 0.001
    settle: float = 0.5
    drop_distance: float = 0.02

    def solimp(self) -> list[float]:
        """MuJoCo's ``solimp`` of every contact: the impedance from ``impedance_min`` (touching) to
        ``impedance_max`` over 1 mm of penetration, MuJoCo's default midpoint and power."""
        return [float(self.impedance_min), float(self.impedance_max), 0.001, 0.5, 2.0]

    def to_json(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def load_sim_params(robot_toml: Path) -> SimParams:
    """The ``[simulate]`` table of a robot description (every key optional; an unknown key or a bad value exits 2)."""
    table = read_toml_file(robot_toml, "robot description")[0].get("simulate", {})
    where = f"robot description {robot_toml}: [simulate]"
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table")
    known = {f.name: f for f in fields(SimParams)}
    values = {}
    for key, value in table.items():
        if key not in known:
            raise InputError(f"{where} has an unknown key {key!r}; known: {', '.join(known)}")
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) and value >= 0
        if not ok or (key != "noslip_iterations" and key != "friction" and value == 0):
            raise InputError(f"{where} {key} = {value!r}; give a positive number")
        values[key] = int(value) if key == "noslip_iterations" else float(value)
    for key in ("impedance_min", "impedance_max"):
        if key in values and values[key] >= 1.0:
            raise InputError(f"{where} {key} = {values[key]!r}; give a number between 0 and 1 (MuJoCo's solimp)")
    params = SimParams(**values)
    if params.impedance_min > params.impedance_max:
        raise InputError(f"{where} impedance_min {params.impedance_min} is over impedance_max "
                         f"{params.impedance_max}; give impedance_min <= impedance_max")
    if params.solref < 2 * params.timestep:
        raise InputError(f"{where} solref {params.solref} is under twice the timestep {params.timestep}; "
                         "MuJoCo needs solref >= 2 timestep")
    return params


def ensemble(base: SimParams, plan_friction: float, runs: int, seed: int) -> list[tuple[str, SimParams]]:
    """``runs`` parameter sets: run 0 nominal (the plan's friction unless the table sets one), then seeded draws of
    friction in [0.35, 0.6], grip force in [0.7, 1.0] of the nominal, and the timestep in [0.5, 1] of the nominal."""
    nominal = replace(base, friction=plan_friction if base.friction is None else base.friction)
    out = [("nominal", nominal)]
    for i in range(1, runs):
        rng = np.random.default_rng([seed, i])
        friction, grip, step = rng.uniform(0.35, 0.6), rng.uniform(0.7, 1.0), rng.uniform(0.5, 1.0)
        out.append((f"seed {i}", replace(nominal, friction=round(float(friction), 4),
                                          grip_force=round(float(grip * base.grip_force), 3),
                                          timestep=round(float(step * base.timestep), 6))))
    return out

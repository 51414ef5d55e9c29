"""What the replay measures at every step: contacts by class, the part's slip in each holding hand and drops, tool
tracking, joint torques against their limits.

Contact classes (a MuJoCo contact is a pair of geoms at penetration ``-dist > 0``):
``robot_fixture`` (a robot geom and a fixture), ``self`` (two robot bodies the planner checks against each
other), ``robot_object`` (a robot geom and the part, except the fingers of a hand that closes on, holds or
opens from it), ``object_fixture`` (the held part and a fixture, except while it is lifted off or set down on
its rest: segments ``lift`` and ``place``). The part resting on fixtures is not a contact of these classes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..io.robotfile import SIDES
from ..poses import invert, rotation_angle


@dataclass
class PairRecord:
    first_t: float
    last_t: float
    depth: float
    steps: int = 1


@dataclass
class Hold:
    """One hand's grip on the part since it began to hold: the part in the tool frame then, the worst slip since."""

    T_tool_part0: np.ndarray
    since: float
    slip: float = 0.0
    turn: float = 0.0


@dataclass
class Monitor:
    model: object
    geom_kind: np.ndarray            # (ngeom,) 0 robot, 1 fixture, 2 part
    geom_finger: np.ndarray          # (ngeom,) the side index of a finger geom, -1 otherwise
    tool_sites: dict
    part_body: int
    drop_distance: float
    contacts: dict = field(default_factory=lambda: {"robot_fixture": {}, "self": {}, "robot_object": {},
                                                    "object_fixture": {}})
    holds: dict = field(default_factory=dict)
    slips: dict = field(default_factory=lambda: {side: {"mm": 0.0, "deg": 0.0, "held_s": 0.0} for side in SIDES})
    drops: list = field(default_factory=list)
    tracking: dict = field(default_factory=lambda: {side: {"mm": 0.0, "deg": 0.0} for side in SIDES})
    torque_ratio: np.ndarray | None = None

    def observe(self, data, t: float, gripping: dict, holding, carried: bool, ref_data, demanded: np.ndarray,
                limits: np.ndarray, dt: float) -> None:
        """Record the step that ended at ``t``: ``gripping`` side -> squeeze level, ``holding`` the segment's
        holding sides, ``carried`` whether the part is carried away from its rests, ``ref_data`` the reference
        posture's data (tool targets), ``demanded`` the servo torques before their clamp, ``limits`` theirs."""
        self._contacts(data, t, gripping, carried)
        T_world_part = _pose(data.xpos[self.part_body], data.xmat[self.part_body])
        for side in SIDES:
            site = self.tool_sites[side]
            T_world_tool = _pose(data.site_xpos[site], data.site_xmat[site])
            T_ref = _pose(ref_data.site_xpos[site], ref_data.site_xmat[site])
            err = self.tracking[side]
            err["mm"] = max(err["mm"], 1000.0 * float(np.linalg.norm(T_world_tool[:3, 3] - T_ref[:3, 3])))
            err["deg"] = max(err["deg"], float(np.degrees(rotation_angle(T_world_tool[:3, :3].T @ T_ref[:3, :3]))))
            self._hold(side, side in holding, invert(T_world_tool) @ T_world_part, t, dt)
        ratio = np.abs(demanded) / limits
        self.torque_ratio = ratio if self.torque_ratio is None else np.maximum(self.torque_ratio, ratio)

    def _hold(self, side: str, held: bool, T_tool_part: np.ndarray, t: float, dt: float) -> None:
        hold = self.holds.get(side)
        if not held:
            self.holds.pop(side, None)
            return
        if hold is None:
            self.holds[side] = Hold(T_tool_part0=T_tool_part, since=t)
            return
        moved = float(np.linalg.norm(T_tool_part[:3, 3] - hold.T_tool_part0[:3, 3]))
        turned = float(np.degrees(rotation_angle(hold.T_tool_part0[:3, :3].T @ T_tool_part[:3, :3])))
        record = self.slips[side]
        record["mm"] = max(record["mm"], 1000.0 * moved)
        record["deg"] = max(record["deg"], turned)
        record["held_s"] += dt
        if moved > self.drop_distance and not any(d["side"] == side and d["since"] == hold.since for d in self.drops):
            self.drops.append({"side": side, "t": t, "since": hold.since, "mm": 1000.0 * moved})

    def _contacts(self, data, t: float, gripping: dict, carried: bool) -> None:
        n = data.ncon
        if n == 0:
            return
        geom = np.asarray(data.contact.geom)[:n]
        depth = -np.asarray(data.contact.dist)[:n]
        for (g1, g2), d in zip(geom, depth):
            if d <= 0.0:
                continue
            k1, k2 = self.geom_kind[g1], self.geom_kind[g2]
            if k1 == k2 == 0:
                kind = "self"
            elif {k1, k2} == {0, 1}:
                kind = "robot_fixture"
            elif {k1, k2} == {0, 2}:
                finger = self.geom_finger[g1 if k1 == 0 else g2]
                if finger >= 0 and gripping[SIDES[finger]] > 0.0:
                    continue
                kind = "robot_object"
            elif {k1, k2} == {1, 2} and carried:
                kind = "object_fixture"
            else:
                continue
            a, b = sorted((self._name(g1), self._name(g2)))
            record = self.contacts[kind].get((a, b))
            if record is None:
                self.contacts[kind][(a, b)] = PairRecord(first_t=t, last_t=t, depth=float(d))
            else:
                record.last_t, record.depth, record.steps = t, max(record.depth, float(d)), record.steps + 1

    def _name(self, g: int) -> str:
        import mujoco

        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, int(g)) or f"geom {g}"


def _pose(xpos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.asarray(xmat).reshape(3, 3)
    T[:3, 3] = xpos
    return T

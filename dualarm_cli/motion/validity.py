"""Which configurations of one segment are valid: the robot layer's collision checker, batched.

A :class:`SegmentCheck` fixes what a segment allows: the joints that move (``active``, the
others at ``q_base``), the arms carrying the object (its pose then follows the first
carrier's tool: ``T_world_object = T_world_tool @ inv(T_object_tool)``) or the object's
fixed pose, and which hands' fingers may touch the object (those that hold, take or
release it). Every query checks the robot against itself (SRDF pairs excepted) and the
fixtures, the object against every other link, and a moving object against the fixtures.
Within ``rest_clearance`` of the rest it is lifted from or set down on, the object touches
its support: there the contact model (``support``, a
:class:`~dualarm_cli.geometry.contact.Fixtures`) judges it instead of the collision pairs, and
the object may sink at most ``sink_allowance`` into any fixture (the allowance a resting
object has); without ``support`` the object is not checked against the fixtures there.

The motion validator's one interface: :meth:`SegmentCheck.states` judges configurations,
:meth:`SegmentCheck.motion` a polyline of straight joint-space pieces and answers a
:class:`Verdict` (free, or the first configuration found in contact and the pairs there).
Every stage of the motion layer (OMPL's motion checks, the path sweeps, the Cartesian lines,
finger moves, the object paths) asks through these two; how a motion is judged between its
waypoints (today: sampled every ``step`` rad, a coarse subset first) lives behind them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np
import pinocchio as pin

from ..io.robotfile import SIDES
from ..robot.collision import CollisionChecker


@dataclass
class SegmentCheck:
    """Batched validity of configurations ``(N, len(active))`` of one segment (see the module doc)."""

    checker: CollisionChecker
    q_base: np.ndarray
    active: np.ndarray
    carriers: Mapping[str, np.ndarray] = field(default_factory=dict)   # side -> T_tool_object (4, 4)
    T_world_object: np.ndarray | None = None
    fingers_free: tuple[str, ...] = ()
    rests: tuple[np.ndarray, ...] = ()        # object poses of the rests it leaves or reaches
    rest_clearance: float = 0.01
    support: object | None = None            # the contact model's Fixtures (world frame), or None
    sink_allowance: float = 0.002
    step: float = 0.005                      # rad: largest joint change between two checked configurations
    checks: int = 0

    def __post_init__(self):
        has_object = self.checker.has_object
        sides = tuple(s for s in SIDES if s in set(self.fingers_free) | set(self.carriers))
        holding = sides if has_object else None
        moves = bool(self.carriers)
        self._mask = self.checker.pair_mask(holding=holding, object_fixtures=moves)
        self._mask_at_rest = self.checker.pair_mask(holding=holding, object_fixtures=False)
        self._carrier = next((s for s in SIDES if s in self.carriers), None)

    def full(self, q_active: np.ndarray) -> np.ndarray:
        """Full configurations ``(N, nq)`` of active joint values ``(N, n_active)``."""
        q_active = np.atleast_2d(q_active)
        q = np.tile(self.q_base, (len(q_active), 1))
        q[:, self.active] = q_active
        return q

    def object_poses(self, q_full: np.ndarray) -> np.ndarray | None:
        """``T_world_object`` (N, 4, 4) at full configurations, (4, 4) when it rests (None without an object)."""
        if not self.checker.has_object:
            return None
        if self._carrier is None:
            return self.T_world_object
        T_tool_object = self.carriers[self._carrier]
        return self.checker.robot.tool_pose(self._carrier, q_full) @ T_tool_object

    def states(self, q_active: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: configuration ``k`` (N, n_active) collides (see the module doc for what is checked)."""
        q = self.full(q_active)
        self.checks += len(q)
        T = self.object_poses(q)
        if T is None or not self.rests or T.ndim == 2:
            return self.checker.collides_masked(q, self._mask, T)
        near = np.zeros(len(q), bool)
        for T_rest in self.rests:
            near |= np.linalg.norm(T[:, :3, 3] - T_rest[:3, 3], axis=1) < self.rest_clearance
        out = np.zeros(len(q), bool)
        for sel, mask in ((near, self._mask_at_rest), (~near, self._mask)):
            if sel.any():
                out[sel] = self.checker.collides_masked(q[sel], mask, T[sel])
        if self.support is not None:
            for k in np.flatnonzero(near & ~out):
                out[k] = self.support.contact(T[k], exact_depth=False).gap < -self.sink_allowance
        return out

    def colliding_pairs(self, q_active: np.ndarray) -> list[str]:
        """Names ``"a/b"`` of the geometry pairs in collision at one configuration ``(n_active,)``."""
        q = self.full(q_active)
        T = self.object_poses(q)
        gm = self.checker.geometry_model
        gd = pin.GeometryData(gm)
        for k, on in enumerate(self._mask):
            gd.activateCollisionPair(k) if on else gd.deactivateCollisionPair(k)
        q_full = self.checker.full_configuration(q, None if T is None else T.reshape(-1, 4, 4)[:1])[0]
        pin.computeCollisions(self.checker.model, self.checker.model.createData(), gm, gd, q_full, False)
        pairs = [gm.collisionPairs[int(k)] for k in np.flatnonzero(self._mask) if gd.collisionResults[int(k)].isCollision()]
        return [f"{gm.geometryObjects[p.first].name}/{gm.geometryObjects[p.second].name}" for p in pairs]

    def motion(self, waypoints: np.ndarray, step: float | None = None, locate: bool = False,
               coarse: int = 8) -> "Verdict":
        """Whether the polyline ``waypoints`` (K, n_active) is free, checked every ``step`` rad (default :attr:`step`).

        Every ``coarse``-th configuration is checked first, so that a colliding motion costs few
        checks; with ``locate``, a hit is followed by the configurations before it, so that the
        verdict's is the first in contact along the motion (and names the pairs in contact there).
        """
        samples = densify(waypoints, self.step if step is None else step)
        first = np.zeros(len(samples), bool)
        first[::coarse] = True
        first[-1] = True
        hit = self._first(samples, first)
        if hit is None:
            hit = self._first(samples, ~first)
        elif locate:
            hit = self._first(samples, ~first & (np.arange(len(samples)) < hit), hit)
        if hit is None:
            return Verdict(True)
        return Verdict(False, samples[hit], tuple(self.colliding_pairs(samples[hit])) if locate else ())

    def _first(self, samples: np.ndarray, which: np.ndarray, default: int | None = None) -> int | None:
        """The index of the first sample of ``which`` (bool mask) that collides, else ``default``."""
        index = np.flatnonzero(which)
        hit = np.flatnonzero(self.states(samples[index])) if len(index) else index
        return int(index[hit[0]]) if len(hit) else default


@dataclass(frozen=True)
class Verdict:
    """A motion's validity: ``free``, or ``q_contact`` (n_active,), a configuration in contact along it (located: the
    first, with the ``pairs`` in contact there, ``"a/b"`` geometry names; none when the object sinks into its support)."""

    free: bool
    q_contact: np.ndarray | None = None
    pairs: tuple[str, ...] = ()


def densify(waypoints: np.ndarray, step: float, min_pieces: int = 1) -> np.ndarray:
    """The polyline ``waypoints`` (K, n) resampled so that no joint moves more than ``step`` between rows.

    Every waypoint is kept; each piece gets at least ``min_pieces`` pieces.
    """
    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    out = [waypoints[:1]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        n = max(min_pieces, int(np.ceil(np.abs(b - a).max() / step)) if np.any(b != a) else 0)
        if n == 0:
            continue
        u = np.arange(1, n + 1)[:, None] / n
        piece = a + u * (b - a)
        piece[-1] = b           # exactly: a + 1.0 * (b - a) may differ from b in the last bit
        out.append(piece)
    return np.concatenate(out)

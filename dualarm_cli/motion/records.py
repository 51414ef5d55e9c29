"""The records of a motion: timed segments and the failure of a motion stage.

A :class:`Segment` is a stretch of motion of one kind (``transit``, ``approach``, ...; see
CONTRACT.md, "The plan's motion") with rows ``q`` (K, nq) of full robot configurations at
times ``t`` (K,) s; between rows the robot moves on the straight line in joint space.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..errors import NoSolution


@dataclass(frozen=True)
class Grip:
    """One hand on the object: grasp index ``grasp`` of that hand's set, ``T_object_tool`` (4, 4), jaw ``width`` (m)."""

    grasp: int
    T_object_tool: np.ndarray
    width: float


@dataclass(frozen=True)
class Segment:
    """One segment of a motion.

    ``kind``: what the moving ``arms`` do; ``holding``: side -> :class:`Grip` of the arms that
    hold the object throughout (the arm whose fingers close or open is not among them);
    ``T_world_object`` (4, 4): where the object rests while no arm holds it, else None;
    ``t`` (K,) s, rising strictly, starting at 0 for a segment on its own; ``q`` (K, nq).
    """

    kind: str
    arms: tuple[str, ...]
    holding: Mapping[str, Grip]
    T_world_object: np.ndarray | None
    t: np.ndarray
    q: np.ndarray

    def starting_at(self, t0: float) -> Segment:
        """The same segment on a clock where it starts at ``t0`` (exactly) s."""
        t = t0 + (self.t - self.t[0])
        t[0] = t0
        return Segment(self.kind, self.arms, self.holding, self.T_world_object, t, self.q)


@dataclass(frozen=True)
class EdgeMotion:
    """The segments of one edge (or of the start or the finish), times from 0; ``duration`` (s)."""

    segments: tuple[Segment, ...]

    @property
    def duration(self) -> float:
        return float(self.segments[-1].t[-1] - self.segments[0].t[0]) if self.segments else 0.0


def join(motions) -> tuple[Segment, ...]:
    """The segments of consecutive :class:`EdgeMotion` records on one clock (each starts where the last ended)."""
    out, clock = [], 0.0
    for motion in motions:
        for seg in motion.segments:
            shifted = seg.starting_at(clock)
            out.append(shifted)
            clock = float(shifted.t[-1])
    return tuple(out)


class MotionFailure(NoSolution):
    """No motion for one stage (``stage``: e.g. ``"transfer of the right arm from pick to handover"``)."""

    def __init__(self, stage: str, reason: str):
        super().__init__(f"stage motion ({stage}): {reason}")
        self.stage = stage
        self.detail = reason


@dataclass(frozen=True)
class Motion:
    """A whole motion: ``joint_names`` (the column order of every row) and its ``segments`` on one clock."""

    joint_names: tuple[str, ...]
    segments: tuple[Segment, ...]

    @property
    def duration(self) -> float:
        return float(self.segments[-1].t[-1] - self.segments[0].t[0]) if self.segments else 0.0

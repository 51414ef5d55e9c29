"""The records of a motion: timed segments and the failure of a motion stage.

A :class:`Segment` is a stretch of motion of one kind (``transit``, ``approach``, ...; see
docs/contract.md, "The plan's motion") with rows ``q`` (K, nq) of full robot configurations at
times ``t`` (K,) s; between rows the robot moves on the straight line in joint space.
One record for both directions: the motion planner builds it, ``contract.motion.motion_to_json``
writes it, ``contract.motion.motion_from_json`` reads it back (for ``dualarm show``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..errors import NoSolution


@dataclass(frozen=True)
class Grip:
    """One hand on the object, in a plan's step and a motion's segment: ``T_object_tool`` (4, 4), the jaw
    ``width`` (m) between the pads and, when planned, the index ``grasp`` of the grasp in that hand's set
    (None when read from a plan's JSON, which does not carry it)."""

    T_object_tool: np.ndarray
    width: float
    grasp: int | None = None


@dataclass(frozen=True)
class Segment:
    """One segment of a motion.

    ``kind``: what the moving ``arms`` do; ``holding``: side -> the :class:`Grip` of each arm that
    holds the object throughout (the arm whose fingers close or open is not among them);
    ``T_world_object`` (4, 4): where the object rests while no arm holds it, else None;
    ``t`` (K,) s, rising strictly, starting at 0 for a segment on its own; ``q`` (K, nq);
    ``margins``: class -> m, the tighter clearance margins this segment kept instead of the plan's (docs/clearance.md),
    ``margins_why`` says why (empty: the plan's margins). ``qd``, ``qdd`` (K, nq): the velocities (rad/s, m/s) and
    accelerations of the rows where the scheduler (:mod:`.schedule`) timed them, else None; ``tasks``: side -> what that
    arm does where both arms move at once (empty otherwise); ``check``: the validity check the segment was planned
    under (:class:`~.validity.SegmentCheck`, not written; the scheduler re-validates the rows it emits with it).
    """

    kind: str
    arms: tuple[str, ...]
    holding: Mapping[str, Grip]
    T_world_object: np.ndarray | None
    t: np.ndarray
    q: np.ndarray
    margins: Mapping[str, float] = field(default_factory=dict)
    margins_why: str = ""
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    tasks: Mapping[str, str] = field(default_factory=dict)
    check: object = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class EdgeMotion:
    """The segments of one edge (or of the start or the finish), each timed from 0 (:func:`.schedule.schedule` puts
    them on one clock); ``duration`` (s): all of them, one after another."""

    segments: tuple[Segment, ...]

    @property
    def duration(self) -> float:
        return float(sum(s.t[-1] - s.t[0] for s in self.segments))


class MotionFailure(NoSolution):
    """No motion for one stage (``stage``: e.g. ``"transfer of the right arm from pick to handover"``)."""

    def __init__(self, stage: str, reason: str):
        super().__init__(f"stage motion ({stage}): {reason}")
        self.stage = stage
        self.detail = reason


class OutOfTime(MotionFailure):
    """A motion stage stopped at the query's deadline (``--time-limit``): not a verdict on the edge, whose motion
    may exist; the search stops rather than drop the edge."""


@dataclass(frozen=True)
class Motion:
    """A whole motion: ``joint_names`` (the column order of every row) and its ``segments`` on one clock;
    ``control_period`` (s): the rows' fixed spacing where the scheduler resampled them, else None."""

    joint_names: tuple[str, ...]
    segments: tuple[Segment, ...]
    control_period: float | None = None

    @property
    def duration(self) -> float:
        return float(self.segments[-1].t[-1] - self.segments[0].t[0]) if self.segments else 0.0

    @property
    def start(self) -> float:
        return float(self.segments[0].t[0])

    @property
    def end(self) -> float:
        return float(self.segments[-1].t[-1])

    def segment_at(self, time: float) -> int:
        """The index of the segment running at ``time`` (at a boundary: the one that begins there)."""
        starts = np.array([s.t[0] for s in self.segments])
        return int(np.clip(np.searchsorted(starts, time, side="right") - 1, 0, len(self.segments) - 1))

    def at(self, time: float) -> tuple[int, np.ndarray]:
        """The segment index and the configuration (J,) at ``time`` (clamped to the motion's span)."""
        index = self.segment_at(time)
        t, q = self.segments[index].t, self.segments[index].q
        k = int(np.clip(np.searchsorted(t, time, side="right") - 1, 0, len(t) - 1))
        if k == len(t) - 1:
            return index, q[k].copy()
        s = float(np.clip((time - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0))
        return index, (1.0 - s) * q[k] + s * q[k + 1]

    def q_by_name(self, q: np.ndarray) -> dict[str, float]:
        return dict(zip(self.joint_names, map(float, q)))

"""What the plan view shows at one time of a plan's motion, as plain records (no viser here): the segment and its
arms, the steps' times on the timeline, and the words of the panels.

A step is placed on the timeline at the motion row nearest to its configuration (the largest joint difference,
rad); the rows between are the straight line in joint space (docs/contract.md, "The plan's motion").
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from ..contract.plan import Plan
from ..io.robotfile import SIDES
from ..motion.records import Motion, Segment


class StepMark(NamedTuple):
    """Step ``index`` (0-based) named ``name`` at time ``t`` (s) of the motion, ``off`` (rad) its largest joint
    difference from the row there (0 when the motion passes through the step, as the contract says it does)."""

    index: int
    name: str
    t: float
    off: float


def step_marks(plan: Plan, motion: Motion) -> tuple[StepMark, ...]:
    """Each step of ``plan`` at the time of the motion row nearest to its configuration."""
    times = np.concatenate([s.t for s in motion.segments])
    rows = np.vstack([s.q for s in motion.segments])
    marks = []
    for i, step in enumerate(plan.steps):
        q = np.array([step.q.get(name, np.nan) for name in motion.joint_names])
        off = np.nanmax(np.abs(rows - q), axis=1)
        k = int(np.argmin(off))
        marks.append(StepMark(i, step.name, float(times[k]), float(off[k])))
    return tuple(marks)


def holders(segment: Segment) -> list[str]:
    """The arms holding the object in ``segment``, right before left."""
    return [s for s in SIDES if s in segment.holding]


def segment_words(motion: Motion, index: int, time: float) -> str:
    """The segment panel: ``Segment i/n: kind``, its span, the moving arms and the holding hands (markdown)."""
    segment = motion.segments[index]
    moving = ", ".join(segment.arms) or "none"
    holding = " + ".join(holders(segment)) or "nothing (the object rests)"
    return (f"**Segment {index + 1}/{len(motion.segments)}: {segment.kind}**  \n"
            f"t = {time:.3f} s of {segment.t[0]:.2f}-{segment.t[-1]:.2f} s  \n"
            f"moving: **{moving}** · holding: **{holding}**")


def clearance_words(approaches: Sequence, shown: str | None) -> str:
    """The clearance panel: per class judged now, its smallest distance (mm), margin and pair, nearest first; the
    class drawn in the scene (``shown``) in bold. ``approaches``: :class:`~dualarm_cli.view.clearance.Approach`."""
    if not approaches:
        return "no pair is judged in this segment"
    lines = ["| class | mm | margin | pair |", "|---|---:|---:|---|"]
    for a in approaches:
        name = f"**{a.cls}**" if a.cls == shown else a.cls
        flag = " ⚠" if a.distance < a.margin or a.distance <= 0 else ""
        lines.append(f"| {name} | {a.distance * 1000:.1f}{flag} | {a.margin * 1000:g} | "
                     f"{_short(a.shapes[0])} ↔ {_short(a.shapes[1])} |")
    return "\n".join(lines)


def _short(shape: str) -> str:
    """A check shape's name without its ``/index`` suffix when it is the link's only shape (``/0``)."""
    return shape[:-2] if shape.endswith("/0") else shape


def approach_label(figure: dict) -> str:
    """A button's words for the check's nearest pair of one class (``clearance`` m, ``t`` s)."""
    return f"{figure['clearance'] * 1000:.1f} mm at {figure['t']:.2f} s"

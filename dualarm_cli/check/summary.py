"""A few lines a person reads instead of the plan's JSON and the report's: ``dualarm check --summary``."""

from __future__ import annotations

from .cell import Report
from .document import Document

SHOWN_FAILURES = 3


def summary_text(doc: Document, report: Report, name: str) -> str:
    """The plan's steps and arms, its motion's duration and the check's verdict (its first failures, if any)."""
    lines = []
    if doc.is_plan:
        arms = sorted({side for step in doc.steps for side in step.holding})
        lines.append(f"{name}: a plan of {len(doc.steps)} steps, held by the {' and '.join(arms) or 'no'} "
                     f"arm{'s' if len(arms) > 1 else ''}")
        lines.append("  steps: " + ", ".join(f"{step.name} ({'+'.join(sorted(step.holding)) or 'no hand'})"
                                             for step in doc.steps))
    else:
        lines.append(f"{name}: a motion without a plan")
    if doc.motion is not None and doc.motion.segments:
        segments = doc.motion.segments
        duration = float(segments[-1].t[-1] - segments[0].t[0])
        lines.append(f"  motion: {duration:.2f} s in {len(segments)} segments "
                     f"({', '.join(dict.fromkeys(s.kind for s in segments))})")
    else:
        lines.append("  motion: none (key postures only)")
    verdict = "valid" if report.ok else f"invalid ({len(report.failures)} claims fail)"
    lines.append(f"  check: {verdict}; {report.checked} claims checked, {len(report.notes)} notes "
                 "(`dualarm check` without --summary prints them)")
    for failure in report.failures[:SHOWN_FAILURES]:
        where = (f" at step {failure.step} ({failure.step_name})" if failure.step is not None else
                 f" in segment {failure.segment}" if failure.segment is not None else "")
        lines.append(f"    {failure.claim}{where}: {failure.detail}")
    return "\n".join(lines)

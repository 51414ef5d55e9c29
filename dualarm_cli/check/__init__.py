"""`dualarm check`: an independent validator of plans and motions (see docs/check.md).

It rebuilds the cell from the document alone (or from the user's scene with ``--scene``) and
judges every claim of docs/contract.md with code of its own: its own JSON reader
(:mod:`.document`), its own robot and collision world on pinocchio and python-fcl
(:mod:`.robot`, :mod:`.world`), its own resting contact and equilibrium (:mod:`.contact`), the
claims about the key postures (:mod:`.steps`) and about the motion (:mod:`.motion`). It imports
nothing of the planner (robot.collision, geometry, grasping, placement, planning).
"""

from __future__ import annotations

from ..params import CheckParams
from .cell import Cell, Document, Failure, Report, Tally, description_claim
from .document import _joint_values, read_document
from .motion import check_motion
from .steps import check_steps
from .summary import summary_text


def check_plan(document, scene=None, initial_q: dict | None = None, params: CheckParams = CheckParams(),
               limits: dict | None = None, summary: str | None = None) -> Report | tuple[Report, str]:
    """Check every claim of docs/contract.md on a plan or ``plan-motion`` answer (its decoded JSON).

    ``scene`` (a scene TOML path) makes the fixtures the user's; ``initial_q`` (joint values by
    name) is the motion's expected first row (it wins over the one the document records, with a note
    when they differ; without it the document's, else the robot's home).
    ``limits`` (any of ``friction``, ``sink_allowance``, ``band``) are the user's contact limits
    (the defaults for the others); a document's own ``contact_params`` count only where tighter.
    ``summary`` (the document's name): also return a few lines for a person (:func:`.summary.summary_text`).
    :class:`InputError` if the document is malformed or its files cannot be loaded.
    """
    doc = read_document(document)
    tally = Tally()
    cell = Cell(doc, tally, scene, params, limits)
    description_claim(cell, tally)
    if doc.is_plan:
        check_steps(cell, tally)
    if doc.motion is None:
        tally.notes.append("the plan has no motion: only its key postures were checked")
    else:
        if initial_q is not None:
            given = _joint_values(initial_q, "--initial-q")
            if doc.initial_q is not None and doc.initial_q != given:
                tally.notes.append("--initial-q differs from the initial_q the document records (at "
                                   + ", ".join(sorted(k for k in set(given) | set(doc.initial_q)
                                                      if given.get(k) != doc.initial_q.get(k))[:3])
                                   + "): the motion is judged to start at --initial-q")
            doc = Document(**{**vars(doc), "initial_q": given})
            cell.doc = doc
        if not doc.is_plan:
            tally.notes.append("a motion without a plan: the claims about steps and the object do not apply")
        check_motion(cell, tally)
    used = {"contact_params": dict(cell.contact),
            "acceleration_limits": cell.robot.acceleration is not None}
    report = Report(tally.checked, tuple(tally.failures), tuple(tally.notes), used, tuple(tally.judged), tally.clearance)
    return report if summary is None else (report, summary_text(doc, report, summary))


__all__ = ["Failure", "Report", "check_plan"]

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
from .controller import check_controller
from .motion import check_motion
from .steps import check_steps


def check_plan(document, scene=None, initial_q: dict | None = None, params: CheckParams = CheckParams()) -> Report:
    """Check every claim of docs/contract.md on a plan or ``plan-motion`` answer (its decoded JSON).

    ``scene`` (a scene TOML path) makes the fixtures the user's; ``initial_q`` (joint values by
    name) is the motion's expected first row when the document does not record one.
    :class:`InputError` if the document is malformed or its files cannot be loaded.
    """
    doc = read_document(document)
    tally = Tally()
    cell = Cell(doc, tally, scene, params)
    description_claim(cell, tally)
    if doc.is_plan:
        check_steps(cell, tally)
    if doc.motion is None:
        tally.notes.append("the plan has no motion: only its key postures were checked")
    else:
        if doc.initial_q is None and initial_q is not None:
            doc = Document(**{**vars(doc), "initial_q": _joint_values(initial_q, "--initial-q")})
            cell.doc = doc
        if not doc.is_plan:
            tally.notes.append("a motion without a plan: the claims about steps and the object do not apply")
        swept = check_motion(cell, tally)
        if swept is not None:
            check_controller(cell, tally, *swept)
    used = {"contact_params": dict(cell.contact),
            "acceleration_limits": cell.robot.acceleration is not None}
    return Report(tally.checked, tuple(tally.failures), tuple(tally.notes), used, tuple(tally.judged), tally.clearance,
                  tally.controller_clearance)


__all__ = ["Failure", "Report", "check_plan"]

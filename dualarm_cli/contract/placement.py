"""The placement line of ``plan-place`` and the goal candidates read from it (docs/contract.md,
"dualarm plan-place", "Goal sets").

A line is ``{"pose", "distance", "object_cluster", "env_cluster", "contact_points",
"stability_margin", "robustness", "contact_params"}`` (world frame, metres): one
:class:`Placement` and the contact parameters it was judged with. :func:`placement_to_json`
writes it; :func:`placements_from_lines` reads a file or stdin of them (``dualarm show
--placements``, ``plan-pickplace --goal -``). A :class:`GoalCandidate` is what
``plan-pickplace`` plans to: the pose and, when the line carries them, its contact parameters,
so that the planner judges the goal with the same friction, sink allowance and band.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Iterator, NamedTuple

import numpy as np

from ..errors import InputError, NoSolution
from ..io.jsonfile import loads_json
from ..params import ContactParams
from ..poses import parse_pose, pose_from_json, pose_to_json
from .contact import contact_from_json, contact_to_json
from .fields import array, finite, numbers, whole


class Placement(NamedTuple):
    """One stable placement (world frame, metres).

    ``T_world_object`` ``(4, 4)``; ``distance`` from the query point to where the
    centre of mass projects onto the supporting environment plane; ``object_cluster``
    (-1: a hull facet spanning clusters) and ``env_cluster`` of the aligned pair;
    ``contact_points`` ``(P, 3)``; ``stability_margin``: support-polygon margin of the
    centre of mass seen along gravity (positive inside); ``robustness``: the equilibrium
    LP's margin (see :class:`dualarm_cli.geometry.support.Equilibrium`). A line read back
    without a field has NaN (or cluster -1, no contact points) there.
    """

    T_world_object: np.ndarray
    distance: float
    object_cluster: int
    env_cluster: int
    contact_points: np.ndarray
    stability_margin: float
    robustness: float


@dataclass(frozen=True)
class GoalCandidate:
    """One goal candidate: the object at ``T_world_object`` (4, 4); ``contact`` as judged by plan-place, or None."""

    T_world_object: np.ndarray
    contact: ContactParams | None = None


def placement_to_json(p: Placement, contact: ContactParams) -> dict:
    """The line of one placement, numbers rounded to 1e-6 (m)."""
    return {"pose": pose_to_json(p.T_world_object), "distance": round(p.distance, 6),
            "object_cluster": p.object_cluster, "env_cluster": p.env_cluster,
            "contact_points": np.round(p.contact_points, 6).tolist(),
            "stability_margin": round(p.stability_margin, 6),
            "robustness": round(p.robustness, 6), "contact_params": contact_to_json(contact)}


def placement_from_json(obj: dict, where: str) -> tuple[Placement, ContactParams | None]:
    """The placement of a line (only ``pose`` required) and its ``contact_params`` (None when absent)."""
    def number(key: str) -> float:
        return finite(obj[key], f"{where}: {key}") if key in obj else float("nan")

    def cluster(key: str) -> int:
        return whole(obj[key], f"{where}: {key}", low=-1) if key in obj else -1

    points = array(obj.get("contact_points", []), f"{where}: contact_points")
    contacts = np.array([numbers(p, 3, f"{where}: contact_points[{k}]") for k, p in enumerate(points)]).reshape(-1, 3)
    contact = obj.get("contact_params")
    placement = Placement(pose_from_json(obj["pose"], f"{where} pose"), number("distance"), cluster("object_cluster"),
                          cluster("env_cluster"), contacts, number("stability_margin"), number("robustness"))
    return placement, None if contact is None else contact_from_json(contact, where)


def placements_from_lines(lines: Iterable[str], what: str,
                          hint: str) -> Iterator[tuple[Placement, ContactParams | None]]:
    """Each placement of ``plan-place``'s JSON Lines (blank lines skipped), with its contact parameters.

    :class:`NoSolution` when a line is plan-place's ``no_plan`` answer; :class:`InputError`
    naming the line for one that is not JSON or has no ``"pose"`` (``hint`` says what to give).
    """
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        where = f"{what}: line {number}"
        obj = loads_json(line, where, hint)
        if isinstance(obj, dict) and obj.get("status") == "no_plan":
            raise NoSolution(f"plan-place found no placement ({obj.get('reason', 'no reason given')})")
        if not isinstance(obj, dict) or "pose" not in obj:
            raise InputError(f'{where} has no "pose"; {hint}')
        yield placement_from_json(obj, where)


def goal_from_json(obj: Any, where: str) -> GoalCandidate:
    """A goal from a pose (JSON object or command-line text) or a plan-place line (``{"pose": ..., ...}``)."""
    if isinstance(obj, str):
        return GoalCandidate(parse_pose(obj, where))
    if isinstance(obj, dict) and "pose" in obj:
        placement, contact = placement_from_json(obj, where)
        return GoalCandidate(placement.T_world_object, contact)
    return GoalCandidate(pose_from_json(obj, where))


def goals_from_lines(lines: Iterable[str], what: str = "--goal -") -> list[GoalCandidate]:
    """Every placement of ``plan-place``'s JSON Lines output as a goal candidate, in order.

    :class:`NoSolution` when the input is plan-place's ``no_plan`` answer; :class:`InputError`
    for a line that is not JSON or has no ``"pose"``, or for no line at all.
    """
    hint = "pipe in the output of `dualarm plan-place`"
    try:
        goals = [GoalCandidate(p.T_world_object, contact) for p, contact in placements_from_lines(lines, what, hint)]
    except NoSolution as exc:
        raise NoSolution(f"no goal: {exc.reason}") from None
    if not goals:
        raise InputError(f"{what}: no placement on stdin; {hint}")
    return goals

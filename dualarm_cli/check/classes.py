"""The clearance classes of `dualarm check` (docs/check.md, "Clearance"): which pairs of bodies a segment judges
against which margin, decided from the check's own robot model and the segment's kind and holders.

Bodies are indexed as :attr:`World.bodies`: the robot's shapes, then the fixtures, then the object. A robot shape
belongs to an arm when its joint is below the arm's first joint; its *gripper* is the last arm link (every shape
on the arm's last joint) and the fingers (shapes on the finger joints). Per segment:

- robot shape vs robot shape (the pair list): a gripper vs the other arm's gripper at a handover
  (``hand_hand``: the ``handover`` segment, the ``approach`` into it, the ``release`` and ``retreat`` out of it),
  else one arm vs the other (``arm_arm``), else ``self``;
- robot shape vs fixture: the gripper of an arm that moves (its arm or finger joints) in an approach, grasp,
  release or retreat while the object rests, or in a place (``hand_fixture_near``), else ``robot_fixture``; each
  arm by its own task (the segment's ``tasks`` where both arms move, else its ``kind``): the other arm's transit in
  a piece whose kind is ``approach`` keeps ``robot_fixture``;
- the object vs a robot shape: the fingers of a hand that holds it, closes on it (grasp, handover) or opens
  (release) are not judged (they touch it by design); that hand's last link, and the gripper of a hand in the
  approach into its grasp or handover or in the retreat out of its release (the segment's kind or an arm's task:
  the regrasping hand's approach beside the other's retreat), are ``fingers_object``; every other shape
  ``robot_object``;
- the carried object vs a fixture: ``object_fixture`` in a holding segment where no arm lifts or places (those
  start or end at a rest, where the sinking claims judge contact; the kind or an arm's task, as a taker's lift beside
  the giver's retreat); a resting object is not judged.
"""

from __future__ import annotations

import numpy as np

from ..io.robotfile import SIDES
from .document import SegmentDoc

CLASSES = ("robot_fixture", "hand_fixture_near", "arm_arm", "hand_hand", "self", "robot_object", "fingers_object",
           "object_fixture")
NOT_JUDGED = -1
_NEAR_REST = {"approach", "grasp", "release", "retreat"}


def body_pairs(world) -> tuple[np.ndarray, np.ndarray]:
    """Every pair of bodies a clearance can concern, as index arrays (P,): the robot's pair list, each robot shape
    with each fixture, the object with each robot shape and each fixture."""
    n, f = len(world.robot.shapes), len(world.fixtures)
    pairs = sorted(world.robot.self_pairs)
    pairs += [(i, n + k) for i in range(n) for k in range(f)]
    if world.object is not None:
        pairs += [(i, n + f) for i in range(n)] + [(n + k, n + f) for k in range(f)]
    a, b = np.array(pairs, dtype=int).reshape(-1, 2).T
    return a, b


def _moving_sides(cell, q: np.ndarray) -> set[str]:
    """The sides whose arm or finger joints change within the segment's rows ``q`` (K, nq)."""
    spec, robot = cell.spec, cell.robot
    travel = np.ptp(q, axis=0) if len(q) else np.zeros(len(robot.names))
    joints = {s: [robot.index(n) for n in spec.arms[s].joints] + list(robot.finger_index[s]) for s in SIDES}
    return {s for s in SIDES if np.max(travel[joints[s]], initial=0.0) > 1e-9}


def _holders_after(segments, i: int) -> set[str]:
    return next((set(s.holding) for s in segments[i + 1:] if s.holding), set())


def _holders_before(segments, i: int) -> set[str]:
    return next((set(s.holding) for s in reversed(segments[:i]) if s.holding), set())


def _at_handover(segments, i: int) -> bool:
    """The handover segment, the approach into it, the release and retreat out of it."""
    kind = segments[i].kind
    if kind == "handover" or (kind == "approach" and i + 1 < len(segments) and segments[i + 1].kind == "handover"):
        return True
    k = i
    while kind in ("release", "retreat") and k > 0:
        k -= 1
        if segments[k].kind == "handover":
            return True
        if segments[k].kind not in ("release", "retreat"):
            return False
    return False


def gripping_sides(segments, i: int) -> set[str]:
    """The sides whose fingers may touch the object in segment ``i``: its holders, the taker closing in a grasp or
    handover, the hand opening in a release."""
    seg = segments[i]
    sides = set(seg.holding)
    if seg.kind in ("grasp", "handover"):                 # the taker closes while the giver holds
        sides |= _holders_after(segments, i)
    if seg.kind == "release":
        sides |= _holders_before(segments, i)
    return sides


def _object_roles(segments, i: int) -> tuple[set[str], set[str]]:
    """(sides whose fingers may touch the object in segment ``i``, sides whose gripper is ``fingers_object``)."""
    seg = segments[i]
    gripping = gripping_sides(segments, i)
    near = set(gripping)
    tasks = _tasks(seg)
    if "approach" in tasks and i + 1 < len(segments) and segments[i + 1].kind in ("grasp", "handover"):
        near |= gripping_sides(segments, i + 1) - set(seg.holding)
    if "retreat" in tasks and i > 0 and segments[i - 1].kind in ("release", "handover"):
        near |= gripping_sides(segments, i - 1) - set(seg.holding)
    return gripping, near


def _tasks(seg: SegmentDoc) -> set[str]:
    """What the arms do in ``seg``: its kind and, where both arms move, each arm's task."""
    return {seg.kind, *seg.tasks.values()}


def segment_classes(cell, segments: list[SegmentDoc], i: int, q: np.ndarray, a: np.ndarray, b: np.ndarray,
                    is_plan: bool) -> np.ndarray:
    """The class (index into CLASSES, or NOT_JUDGED) of each pair ``(a, b)`` (:func:`body_pairs`) in segment ``i``
    with rows ``q`` (K, nq)."""
    robot, seg = cell.robot, segments[i]
    n, f = len(robot.shapes), len(cell.world.fixtures)
    side = np.array([{"right": 0, "left": 1}.get(s, -1) for s in robot.side_of] + [-1] * (f + 1))
    gripper = {s: np.zeros(n + f + 1, bool) for s in SIDES}
    fingers = {s: np.zeros(n + f + 1, bool) for s in SIDES}
    for s in SIDES:
        gripper[s][list(robot.gripper[s])] = True
        fingers[s][list(robot.fingers[s])] = True
    cls = np.full(len(a), NOT_JUDGED)
    robot_pair, fixture_pair = b < n, (a < n) & (b >= n) & (b < n + f)
    sided = (side[a] >= 0) & (side[b] >= 0) & (side[a] != side[b])
    grippers = (gripper["right"][a] & gripper["left"][b]) | (gripper["left"][a] & gripper["right"][b])
    cls[robot_pair] = CLASSES.index("self")
    cls[robot_pair & sided] = CLASSES.index("arm_arm")
    if _at_handover(segments, i):
        cls[robot_pair & grippers] = CLASSES.index("hand_hand")
    cls[fixture_pair] = CLASSES.index("robot_fixture")
    for s in _moving_sides(cell, q):
        if seg.task(s) == "place" or (seg.task(s) in _NEAR_REST and not seg.holding):
            cls[fixture_pair & gripper[s][a]] = CLASSES.index("hand_fixture_near")
    if is_plan:
        object_robot, object_fixture = (b == n + f) & (a < n), (b == n + f) & (a >= n)
        cls[object_robot] = CLASSES.index("robot_object")
        gripping, near = _object_roles(segments, i)
        for s in near:
            cls[object_robot & gripper[s][a]] = CLASSES.index("fingers_object")
        for s in gripping:
            cls[object_robot & fingers[s][a]] = NOT_JUDGED
        if seg.holding and not _tasks(seg) & {"lift", "place"}:
            cls[object_fixture] = CLASSES.index("object_fixture")
    return cls


def segment_margins(doc, seg: SegmentDoc) -> np.ndarray:
    """(len(CLASSES),) margins (m) of a segment: its own, else the plan's, else 0 (contact only)."""
    plan = doc.margins or {}
    return np.array([seg.margins.get(c, plan.get(c, 0.0)) for c in CLASSES])

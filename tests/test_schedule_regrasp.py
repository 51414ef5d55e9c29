"""Issue 22, a put-down taken again by the other hand (docs/motion.md, "Execution"): the regrasping arm's approach runs
while the arm that set the part down and opened still retreats; it closes only on a part at rest that the other hand
has let go and left. Judged from the emitted rows (joint values, FK, python-fcl distances), not the scheduler's
bookkeeping."""

import json

import numpy as np
import pytest

from dualarm_cli.motion import schedule as scheduler
from dualarm_cli.motion.records import EdgeMotion

from conftest import DEMO_SCENE, on_table
from test_motion import dbs, in_tray  # noqa: F401 (fixtures)
from test_schedule import PERIOD, _Cell, _segment

WITHOUT = scheduler.CONCURRENT - {("approach", "retreat")}     # the pairs of main's scheduler before this one


def _put_down_and_regrasp():
    """The right arm sets the part down (joint 0 from 1.0 to 0.6), opens (finger 1 to 0.04), retreats (joint 0 to 0.5)
    and goes home (0); then the left arm travels (joint 2 to 0.5), approaches (to 0.6), closes (finger 3 to 0.01) and
    lifts (to 0.7)."""
    q = np.array([1.0, 0.01, 0.0, 0.04])
    place = [_segment("place", "right", q, 0, 0.6, holding=("right",))]
    leave = [_segment("release", "right", place[-1].q[-1], 1, 0.04)]
    leave.append(_segment("retreat", "right", leave[-1].q[-1], 0, 0.5))
    leave.append(_segment("transit", "right", leave[-1].q[-1], 0, 0.0))
    leave.append(_segment("transit", "left", leave[-1].q[-1], 2, 0.5))
    leave.append(_segment("approach", "left", leave[-1].q[-1], 2, 0.6))
    leave.append(_segment("grasp", "left", leave[-1].q[-1], 3, 0.01))
    lift = [_segment("lift", "left", leave[-1].q[-1], 2, 0.7, holding=("left",))]
    return [EdgeMotion(tuple(place)), EdgeMotion(tuple(leave)), EdgeMotion(tuple(lift))]


def _first(t, hit) -> float:
    return float(t[np.flatnonzero(hit)[0]])


@pytest.mark.parametrize("pairs", ["branch", "main"])
def test_the_regrasping_arm_approaches_while_the_other_retreats_and_closes_on_a_part_let_go(pairs, monkeypatch):
    """By the rows: the left arm's approach (joint 2 past 0.5) begins before the right arm's retreat ends (joint 0 down
    to 0.5); the left fingers close only once the right fingers are open and the right arm has retreated; the pieces
    in between hold nothing (the part rests), the pieces after the close are held by the left. Main's scheduler (the
    pair not allowed) waits for the retreat's end: the overlap assertion fails there."""
    if pairs == "main":
        monkeypatch.setattr(scheduler, "CONCURRENT", WITHOUT)
    pieces = scheduler.schedule(_Cell(), _put_down_and_regrasp(), PERIOD)
    t, rows = np.concatenate([p.t for p in pieces]), np.vstack([p.q for p in pieces])
    retreated = _first(t, rows[:, 0] <= 0.5 + 1e-9)
    approaching = _first(t, rows[:, 2] > 0.5 + 1e-9)
    closing = _first(t, rows[:, 3] < 0.04 - 1e-9)
    opening, opened = _first(t, rows[:, 1] > 0.01 + 1e-9), _first(t, rows[:, 1] >= 0.04 - 1e-9)
    assert opened <= retreated <= closing                   # the right hand lets go and leaves before the left closes
    assert np.all(rows[t >= closing - 1e-9, 0] <= 0.5 + 1e-9)
    for p in pieces:            # held by the right up to its release, then at rest (no hand holds it), then the left's
        done = p.t[0] >= closing - 1e-9
        assert set(p.holding) == ({"left"} if done else {"right"} if p.t[-1] <= opening else set()), p.kind
        assert (p.T_world_object is None) == bool(p.holding)
    if pairs == "main":
        assert approaching >= retreated - 1e-9
        return
    assert approaching <= retreated - 0.1, (approaching, retreated)
    beside = next(p for p in pieces if p.tasks.get("left") == "approach")
    assert beside.tasks == {"right": "retreat", "left": "approach"} and beside.kind == "retreat"


def test_the_taker_lifts_while_the_giver_retreats_from_the_part_both_held_at_rest():
    """Both hands hold the part at rest; the right opens (finger 1 to 0.04) and retreats (joint 0 to 0.5), then goes
    home; the left lifts (joint 2 to 0.2) and carries (to 1.0). The left's lift begins before the right's retreat ends,
    never before the right has opened; the piece where both run is the retreat beside the lift, held by the left (the
    part moves with it)."""
    q = np.array([0.6, 0.01, 0.0, 0.01])
    leave = [_segment("release", "right", q, 1, 0.04, holding=("left",))]
    leave.append(_segment("retreat", "right", leave[-1].q[-1], 0, 0.5, holding=("left",)))
    leave.append(_segment("transit", "right", leave[-1].q[-1], 0, 0.0, holding=("left",)))
    carry = [_segment("lift", "left", leave[-1].q[-1], 2, 0.2, holding=("left",))]
    carry.append(_segment("transfer", "left", carry[-1].q[-1], 2, 1.0, holding=("left",)))
    for pairs, overlap in ((scheduler.CONCURRENT, True), (scheduler.CONCURRENT - {("lift", "retreat")}, False)):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(scheduler, "CONCURRENT", pairs)
            pieces = scheduler.schedule(_Cell(), [EdgeMotion(tuple(leave)), EdgeMotion(tuple(carry))], PERIOD)
        t, rows = np.concatenate([p.t for p in pieces]), np.vstack([p.q for p in pieces])
        opened, retreated = _first(t, rows[:, 1] >= 0.04 - 1e-9), _first(t, rows[:, 0] <= 0.5 + 1e-9)
        lifting = _first(t, rows[:, 2] > 1e-9)
        assert opened <= lifting
        assert (lifting <= retreated - 0.1) == overlap, (lifting, retreated)
        assert all(set(p.holding) == {"left"} for p in pieces)
        if overlap:
            beside = next(p for p in pieces if p.tasks.get("left") == "lift")
            assert beside.tasks == {"right": "retreat", "left": "lift"} and beside.kind == "retreat"


@pytest.fixture(scope="module")
def regrasp(dbs, in_tray, tmp_path_factory):  # noqa: F811
    """The demo query forced to put the part down and take it again (the right hand sets it down, the left takes it:
    the graph's cheapest), planned as a user plans it, and its JSON file."""
    from dualarm_cli.planning.pickplace import execution_params, plan_pickplace

    plan = plan_pickplace(dbs[0], DEMO_SCENE, on_table(0.7, -0.7), in_tray, strategy="place-regrasp", workers=1,
                          motion_params=execution_params(PERIOD, False), time_limit=120)
    answer = json.loads(json.dumps(plan.to_json()))
    path = tmp_path_factory.mktemp("regrasp") / "plan.json"
    path.write_text(json.dumps(answer))
    return answer, path


def test_a_put_down_taken_by_the_other_hand_closes_on_a_resting_part_and_passes_check_and_physics(regrasp, dualarm):
    """The plan's put-down is taken again by the other hand: from the setting-down hand's release to the other's close
    no hand holds the part, which lies still at the put-down pose; by FK the closing hand's tool holds still while it
    closes, the other hand has opened (its fingers wider than its grip at its release) and is off the part by
    then. `dualarm check`
    passes the plan (every claim, the margins swept)."""
    from hand_distances import HandDistances
    from test_motion import assert_motion_executes_plan

    plan, path = regrasp
    put, take = plan["steps"][1], plan["steps"][2]
    assert (put["name"], take["name"]) == ("regrasp_place", "regrasp_pick")
    (setter, grip), = put["holding"].items()
    (taker, _), = take["holding"].items()
    assert setter != taker
    segments, names = plan["motion"]["segments"], plan["motion"]["joint_names"]
    release = next(k for k, s in enumerate(segments) if s["kind"] == "release" and setter in s["arms"])
    close = next(k for k, s in enumerate(segments) if k > release and s["kind"] == "grasp")
    rest = np.array(segments[release]["object_pose"]["xyz"])
    for s in segments[release:close + 1]:                        # nothing holds it: it lies still where it was put
        assert s["holding"] == {} and np.allclose(s["object_pose"]["xyz"], rest, atol=1e-9)
    cell = HandDistances(plan)
    q_close = np.array(segments[close]["q"])
    tool = np.array([cell.tool_pose(q, taker)[:3, 3] for q in q_close])
    assert np.ptp(tool, axis=0).max() <= 1e-9                    # the closing hand holds still
    finger = names.index(next(n for n in names if n.startswith(setter[0] + "_gripper") and "finger" in n))
    opened = np.array(segments[release]["q"])[[0, -1], finger]
    assert abs(opened[1]) > abs(opened[0]) + 1e-3                # the setter opened before it went ...
    T_part = cell.object_pose(np.array(segments[release]["q"][0]), setter, grip)
    off = cell.at(q_close[0], T_part, [(f"{setter} gripper", "object")])[(f"{setter} gripper", "object")]
    assert off >= plan["margins"]["fingers_object"]              # ... and is off the part when the other closes
    assert_motion_executes_plan(plan)
    r = dualarm("check", path, "--scene", DEMO_SCENE)
    assert r.returncode == 0 and json.loads(r.stdout)["status"] == "valid", r.stdout[:2000]


@pytest.mark.xfail(strict=True, reason="MuJoCo: the left hand's regrasp lets the part slip 20 mm in the hand during "
                   "its lift (the same plan and schedule as main's; found by overlap3, not fixed)")
def test_the_put_down_and_regrasp_replays_in_physics_to_its_goal(regrasp, dualarm):
    _, path = regrasp
    r = dualarm("simulate", path, "--scene", DEMO_SCENE)
    assert r.returncode == 0, (r.stdout[:2000], r.stderr)
    (run,) = json.loads(r.stdout)["runs"]
    assert run["final_error"]["mm"] < 5.0 and run["drops"] == []


def test_check_judges_each_arm_by_its_task_beside_a_retreat(regrasp):
    """`dualarm check`'s own classes (its robot model, the segment's kind and tasks), on the plan's segments given the
    tasks the scheduler writes where two run at once: the regrasping hand approaching beside the other's retreat keeps
    fingers_object from the part (not robot_object), and a taker lifting the part beside the giver's retreat is judged
    by the sinking claims, not object_fixture. Without the tasks (each arm by the kind alone) neither is so."""
    from dataclasses import replace

    from dualarm_cli.check.cell import Cell, Tally
    from dualarm_cli.check.classes import CLASSES, NOT_JUDGED, body_pairs, segment_classes
    from dualarm_cli.check.document import read_document

    plan, _ = regrasp
    cell = Cell(read_document(plan), Tally(), DEMO_SCENE)
    segments = cell.doc.motion.segments
    (setter, _), = plan["steps"][1]["holding"].items()
    (taker, _), = plan["steps"][2]["holding"].items()
    release = next(k for k, s in enumerate(segments) if s.kind == "release")      # the setter's, at the put-down
    close = next(k for k, s in enumerate(segments) if k > release and s.kind == "grasp")
    retreat = segments[release + 1]
    assert retreat.kind == "retreat"
    a, b = body_pairs(cell.world)
    column = [plan["motion"]["joint_names"].index(n) for n in cell.robot.names]
    n, f = len(cell.robot.shapes), len(cell.world.fixtures)
    taker_hand = np.isin(a, sorted(cell.robot.gripper[taker])) & (b == n + f)
    for tasks, expected in (({setter: "retreat", taker: "approach"}, "fingers_object"), ({}, "robot_object")):
        beside = replace(retreat, tasks=tasks)
        rows = np.asarray(beside.q, float)[:, column]
        cls = segment_classes(cell, [segments[release], beside, *segments[close:close + 2]], 1, rows, a, b, True)
        assert set(cls[taker_hand]) == {CLASSES.index(expected)}, (tasks, set(cls[taker_hand]))
    object_fixture = (a >= n) & (a < n + f) & (b == n + f)
    held = {taker: segments[close + 1].holding[taker]}
    for tasks, expected in (({setter: "retreat", taker: "lift"}, NOT_JUDGED), ({}, CLASSES.index("object_fixture"))):
        beside = replace(retreat, holding=held, T_world_object=None, tasks=tasks)
        rows = np.asarray(beside.q, float)[:, column]
        cls = segment_classes(cell, [segments[release], beside], 1, rows, a, b, True)
        assert set(cls[object_fixture]) == {expected}, (tasks, set(cls[object_fixture]))

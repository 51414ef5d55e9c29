"""`no_plan` answers a person can read (issue 24, item 5): a short reason first, then ``details`` with each goal
candidate's reason and stages, the stages they all share said once in ``common``; ``status`` and ``reason`` as
programs read them."""

import json

import pytest

from conftest import DEMO_SCENE, OBJECTS, run_cli

UNREACHABLE_START = "1.17,0.0,-0.1699,0,0,0,1"     # the bar at the table's far edge: no hand reaches it


@pytest.fixture(scope="module")
def bar(tmp_path_factory, small_params):
    out = tmp_path_factory.mktemp("noplan") / "bar.h5"
    assert run_cli("build-db", "--object", OBJECTS / "bar.stl", "--out", out, "--params", small_params).returncode == 0
    return out


def plan(bar, *goals):
    r = run_cli("plan-pickplace", "--postures-only", "--object-db", bar, "--scene", DEMO_SCENE,
                "--start", UNREACHABLE_START, *[a for g in goals for a in ("--goal", g)])
    assert r.returncode == 1, r.stderr
    return json.loads(r.stdout), r.stderr


def test_candidates_that_fail_alike_are_said_once(bar):
    goals = [f"0.7,{y},-0.1699,0,0,0,1" for y in (-0.5, -0.45, -0.4, -0.35)]
    answer, stderr = plan(bar, *goals)
    assert answer["status"] == "no_plan" and set(answer) == {"status", "reason", "details"}
    reason = answer["reason"]
    assert reason == ("none of the 4 goal candidates has a plan: goals 0-3: no auto plan: stage start grasps: no grasp "
                      "of either hand is reachable and collision-free at the start (details.candidates has each "
                      "candidate's stages)")
    assert stderr.strip() == f"No plan: {reason}"
    details = answer["details"]
    assert [c["goal"] for c in details["candidates"]] == [0, 1, 2, 3]
    assert all(c["reason"] == "no auto plan: stage start grasps: no grasp of either hand is reachable and "
               "collision-free at the start" for c in details["candidates"])
    # the start's grasp filters are the same for every candidate: in common, not repeated per candidate
    start = [s for s in details["common"] if "at the start" in s]
    assert len(start) == 2 and all(" of 60 grasps" in s for s in start)
    assert not any("at the start" in s for c in details["candidates"] for s in c["stages"])


def test_one_candidate_has_its_stages_in_details(bar):
    answer, _ = plan(bar, "0.7,-0.5,-0.1699,0,0,0,1")
    assert answer["reason"] == ("no auto plan: stage start grasps: no grasp of either hand is reachable and "
                                "collision-free at the start")
    (candidate,) = answer["details"]["candidates"]
    assert candidate["goal"] == 0 and answer["details"]["common"] == []
    assert any(s.startswith("right hand at the start: ") for s in candidate["stages"])
    assert any(s.startswith("one left arm: ") for s in candidate["stages"])


def test_a_goal_that_fails_before_the_search_has_no_stages(bar):
    answer, _ = plan(bar, "0.7,-0.5,-0.10,0,0,0,1", "0.7,-0.5,-0.1699,0,0,0,1")
    first, second = answer["details"]["candidates"]
    assert "does not touch the fixtures" in first["reason"] and first["stages"] == []
    assert answer["reason"].startswith("none of the 2 goal candidates has a plan: goal 0: the object at the goal pose "
                                       "does not touch") and "; goal 1: no auto plan: stage start grasps" in answer["reason"]
    assert len(answer["reason"]) < 500 and second["stages"]


def test_a_goal_line_with_a_looser_allowance_gets_a_note(bar):
    line = json.dumps({"pose": {"xyz": [0.7, -0.5, -0.1699], "quat_xyzw": [0, 0, 0, 1]},
                       "contact_params": {"friction": 0.5, "sink_allowance": 0.03, "band": 0.0002}})
    r = run_cli("plan-pickplace", "--postures-only", "--object-db", bar, "--scene", DEMO_SCENE,
                "--start", UNREACHABLE_START, "--goal", "-", input=line + "\n")
    assert r.returncode == 1
    assert r.stderr.splitlines()[0] == ("Note: goal 0 is judged with its line's looser sink_allowance 0.03 (default "
                                        "0.002); `dualarm check` judges the plan with the defaults unless given the "
                                        "same flags")
    absurd = line.replace("0.03", "10")                     # the contract's limit bounds what a line may claim
    r = run_cli("plan-pickplace", "--postures-only", "--object-db", bar, "--scene", DEMO_SCENE,
                "--start", UNREACHABLE_START, "--goal", "-", input=absurd + "\n")
    assert r.returncode == 2 and "sink_allowance 10.0 must be a number >= 0 and <= 0.05 (m)" in r.stderr

"""Goal sets and batch queries of `plan-pickplace`, end to end as a user runs them: the first feasible goal
candidate wins and the plan names it; a batch answers every line in order with its id, gives the one-query
command's plan for the same seed, survives bad lines and exits 0 / 1 / 2 as docs/contract.md says."""

import json

import numpy as np
import pytest

from dualarm_cli.contract.placement import goals_from_lines
from dualarm_cli.errors import InputError
from dualarm_cli.poses import pose_to_json
from conftest import DEMO_SCENE, OBJECTS, same_pose, tray_db

TRAY_POSE = "0.65,0.65,-0.18,0,0,0,1"
RIGHT_ONLY = "0.7,-0.7,-0.1499,0,0,0,1"       # on the table where only the right arm reaches
SHARED = "0.5,-0.3,-0.1499,0,0,0,1"           # on the table where both arms reach
IN_THE_AIR = {"xyz": [0.6, -0.3, 0.2], "quat_xyzw": [0.0, 0.0, 0.0, 1.0]}   # no rest: not a feasible goal
FAR_AWAY = {"xyz": [1.6, 0.0, -0.1499], "quat_xyzw": [0.0, 0.0, 0.0, 1.0]}  # on no fixture, out of reach


@pytest.fixture(scope="module")
def cell(tmp_path_factory, dualarm_module):
    out = tmp_path_factory.mktemp("batch")
    params = out / "params.toml"
    params.write_text("[grasp]\nmax_grasps = 120\n\n[regrasp]\nhandover_grid = [1, 1, 2]\n")
    part, tray = out / "l_bracket.h5", tray_db(tmp_path_factory)      # the tray's built once a run (conftest.py)
    r = dualarm_module("build-db", "--object", OBJECTS / "l_bracket.stl", "--out", part, "--params", params)
    assert r.returncode == 0, r.stderr
    place = dualarm_module("plan-place", "--object-db", part, "--env-db", tray, "--env-pose", TRAY_POSE,
                           "--point", "0,0,0.01", "--top", "3")
    assert place.returncode == 0, place.stderr
    return {"db": part, "placements": place.stdout.splitlines()}


@pytest.fixture(scope="module")
def dualarm_module():
    from conftest import run_cli
    return run_cli


def pickplace(run, cell, *args, input=None):
    return run("plan-pickplace", "--postures-only", "--object-db", cell["db"], "--scene", DEMO_SCENE, *args, input=input)


def test_goal_sets_the_first_feasible_candidate_wins(cell, dualarm):
    tray = [json.loads(line) for line in cell["placements"]]
    # stdin: an unreachable goal first, then plan-place's lines; a repeated --goal before them comes first
    lines = [json.dumps({"pose": FAR_AWAY, "distance": 0.0}), *cell["placements"]]
    r = pickplace(dualarm, cell, "--start", RIGHT_ONLY, "--goal", json.dumps(IN_THE_AIR), "--goal", "-",
                  input="\n".join(lines) + "\n")
    assert r.returncode == 0, r.stderr
    plan = json.loads(r.stdout)
    assert plan["goal_index"] == 2 and same_pose(plan["goal"], tray[0]["pose"])
    assert same_pose(plan["steps"][-1]["object_pose"], tray[0]["pose"])
    # (one goal gets goal_index 0, and no feasible candidate a reason for each: in the batch tests below)


def test_goal_lines_are_validated(cell):
    good = cell["placements"][0]
    contact = json.dumps({**json.loads(good), "contact_params": {"friction": 0.3, "sink_allowance": 0.002,
                                                                  "band": 0.0002}})
    goals = goals_from_lines([good, "", contact])
    # plan-place's lines carry the contact parameters they were judged with (the defaults here)
    assert len(goals) == 2 and goals[0].contact.friction == 0.5 and goals[1].contact.friction == 0.3
    np.testing.assert_allclose(goals[0].T_world_object, goals[1].T_world_object)
    bad_contact = json.dumps({**json.loads(good), "contact_params": {"friction": -1, "sink_allowance": 0, "band": 0}})
    for lines, match in (([good, "nope"], "line 2: malformed JSON"), (['{"distance": 1}'], 'line 1 has no "pose"'),
                         ([bad_contact], "friction"), ([], "no placement")):
        with pytest.raises(InputError, match=match):
            goals_from_lines(lines)


def test_batch_answers_every_line_in_order_as_the_single_command_does(cell, dualarm, tmp_path):
    goal = json.loads(cell["placements"][0])["pose"]
    queries = [{"id": "q1", "start": RIGHT_ONLY, "goal": goal},
               {"id": 7, "start": pose_to_json(np.array([[0, -1, 0, 0.72], [1, 0, 0, -0.68], [0, 0, 1, -0.1499],
                                                          [0, 0, 0, 1.0]])),
                "goal": [IN_THE_AIR, goal], "strategy": "handover"},
               "not a query {",
               {"id": "heavy", "start": SHARED, "goal": goal, "mass": 100.0},
               {"id": "nowhere", "start": RIGHT_ONLY, "goal": [IN_THE_AIR, FAR_AWAY]},
               {"id": "typo", "start": SHARED, "goal": goal, "strategey": "left"}]
    text = "\n".join(q if isinstance(q, str) else json.dumps(q) for q in queries) + "\n"
    file = tmp_path / "queries.jsonl"
    file.write_text(text)
    r = pickplace(dualarm, cell, "--queries", file, "--seed", "3")
    assert r.returncode == 2, r.stderr
    answers = [json.loads(line) for line in r.stdout.splitlines()]
    assert [a["id"] for a in answers] == ["q1", 7, None, "heavy", "nowhere", "typo"]
    assert [a["status"] for a in answers] == ["ok", "ok", "error", "no_plan", "no_plan", "error"], answers[1].get("reason")
    assert answers[0]["goal_index"] == 0
    assert answers[1]["goal_index"] == 1 and answers[1]["strategy"] == "handover"
    assert "line 3" in answers[2]["error"] and "strategey" in answers[5]["error"]
    assert "payload" in answers[3]["reason"]
    # no feasible candidate: the reason gives each candidate's failing stage
    reason = answers[4]["reason"]
    assert "goal 0: " in reason and "goal 1: " in reason and ("stably" in reason or "does not touch" in reason)
    # the same queries one command each: the same plans, byte for byte but for the timings
    single = [pickplace(dualarm, cell, "--start", RIGHT_ONLY, "--goal", json.dumps(goal), "--seed", "3"),
              pickplace(dualarm, cell, "--start", json.dumps(queries[1]["start"]), "--goal", json.dumps(IN_THE_AIR),
                        "--goal", json.dumps(goal), "--strategy", "handover", "--seed", "3")]
    for one, answer in zip(single, answers[:2]):
        assert one.returncode == 0, one.stderr
        expected = json.loads(one.stdout)
        for plan in (expected, answer):
            plan.pop("timing_s")
        answer.pop("id")
        assert json.dumps(answer) == json.dumps(expected)


def test_batch_exit_codes_and_stdin(cell, dualarm):
    goal = json.loads(cell["placements"][0])["pose"]
    ok = json.dumps({"id": 1, "start": RIGHT_ONLY, "goal": goal})
    none = json.dumps({"id": 2, "start": RIGHT_ONLY, "goal": IN_THE_AIR})
    r = pickplace(dualarm, cell, "--queries", "-", "--workers", "1", input=ok + "\n\n" + ok + "\n")
    assert r.returncode == 0 and [json.loads(a)["status"] for a in r.stdout.splitlines()] == ["ok", "ok"]
    one, two = ({k: v for k, v in json.loads(a).items() if k != "timing_s"} for a in r.stdout.splitlines())
    assert one == two                                   # the same query twice in one session: the same plan
    r = pickplace(dualarm, cell, "--queries", "-", input=ok + "\n" + none + "\n")
    assert r.returncode == 1 and [json.loads(a)["status"] for a in r.stdout.splitlines()] == ["ok", "no_plan"]
    r = pickplace(dualarm, cell, "--queries", "-", "--start", RIGHT_ONLY, input=ok)
    assert r.returncode == 2 and "--queries" in r.stderr and "Traceback" not in r.stderr
    r = pickplace(dualarm, cell, "--queries", "/nonexistent/q.jsonl")
    assert r.returncode == 2 and "q.jsonl" in r.stderr and "Traceback" not in r.stderr

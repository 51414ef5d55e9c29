"""`dualarm plan-place` end to end, as a user runs it: JSON Lines, exit codes, errors."""

import json

import numpy as np
import pytest

from conftest import bar_and_tray


@pytest.fixture(scope="module")
def dbs(tmp_path_factory, small_params):
    return bar_and_tray(tmp_path_factory, small_params)


def test_placements_are_json_lines_nearest_first(dualarm, dbs):
    bar, tray = dbs
    env_pose = '{"xyz": [0.65, 0.55, -0.2], "quat_xyzw": [0, 0, 0, 1]}'
    result = dualarm("plan-place", "--object-db", bar, "--env-db", tray, "--point", "0.03,0.02,0.01",
                     "--env-pose", env_pose, "--top", "3", "--verbose")
    assert result.returncode == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(lines) == 3
    assert [p["distance"] for p in lines] == sorted(p["distance"] for p in lines)
    for p in lines:
        assert set(p) >= {"pose", "distance", "object_cluster", "env_cluster", "contact_points", "stability_margin"}
        assert np.linalg.norm(p["pose"]["quat_xyzw"]) == pytest.approx(1.0)
        # contact points are in the world: the tray floor (z = 0.01 in the tray) is at z = -0.19
        assert np.allclose(np.array(p["contact_points"])[:, 2], -0.19, atol=1e-3)
        assert p["stability_margin"] > 0
    assert "convexity_pruned" in result.stderr


def test_friction_and_seed_flags_are_accepted_and_deterministic(dualarm, dbs):
    bar, tray = dbs
    args = ["plan-place", "--object-db", bar, "--env-db", tray, "--point", "0,0,0.01", "--friction", "0",
            "--seed", "7", "--top", "4"]
    first, second = dualarm(*args), dualarm(*args)
    assert first.returncode == 0 and first.stdout == second.stdout


def test_point_beyond_the_radius_exits_1_with_a_reason(dualarm, dbs):
    bar, tray = dbs
    result = dualarm("plan-place", "--object-db", bar, "--env-db", tray, "--point", "0,0,0.5", "--radius", "0.05")
    assert result.returncode == 1
    answer = json.loads(result.stdout)
    assert answer["status"] == "no_plan" and "--radius" in answer["reason"]
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize("swap", ["object_as_env", "env_as_object"])
def test_database_of_the_wrong_kind_exits_2(dualarm, dbs, swap):
    bar, tray = dbs
    object_db, env_db = (bar, bar) if swap == "object_as_env" else (tray, tray)
    result = dualarm("plan-place", "--object-db", object_db, "--env-db", env_db, "--point", "0,0,0.01")
    assert result.returncode == 2
    assert result.stdout == ""
    error = result.stderr.strip().splitlines()
    assert len(error) == 1 and error[0].startswith("Error: ")
    assert ("--env-db" if swap == "object_as_env" else "--object-db") in error[0]


@pytest.mark.parametrize("flag, value", [("--point", "0,0"), ("--point", "0,nan,0"), ("--env-pose", "1,2,3"),
                                         ("--friction", "-1"), ("--top", "0"), ("--radius", "-0.1")])
def test_malformed_flags_exit_2_naming_the_flag(dualarm, dbs, flag, value):
    bar, tray = dbs
    args = {"--point": "0,0,0.01", flag: value}
    result = dualarm("plan-place", "--object-db", bar, "--env-db", tray, *[x for kv in args.items() for x in kv])
    assert result.returncode == 2
    assert result.stderr.startswith("Error: ") and flag in result.stderr and "Traceback" not in result.stderr

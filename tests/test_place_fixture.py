"""`plan-place --scene SCENE.toml --fixture NAME` (issue 24): the fixture's pose and mesh come from the scene, so
the answers are those of --env-db and --env-pose copied by hand; every wrong combination exits 2 naming it."""

import json

import pytest

from conftest import DEMO_SCENE, OBJECTS, assert_input_error, bar_and_tray, run_cli

TRAY_POSE = "0.65,0.65,-0.18,0,0,0,1"        # the tray's pose in scenes/demo.toml


@pytest.fixture(scope="module")
def dbs(tmp_path_factory, small_params):
    groove = tmp_path_factory.mktemp("fixture") / "groove.h5"
    bar, tray = bar_and_tray(tmp_path_factory, small_params)      # built once a run (conftest.py)
    assert run_cli("build-db", "--environment", OBJECTS / "fixtures" / "v_groove.stl", "--out", groove).returncode == 0
    return bar, tray, groove


def place(*args):
    r = run_cli("plan-place", "--point", "0,0,0.01", "--top", "3", *args)
    assert r.returncode == 0, r.stderr
    return [json.loads(line) for line in r.stdout.splitlines()]


def test_a_fixture_by_name_gives_the_placements_of_its_pose_copied_by_hand(dbs):
    bar, tray, _ = dbs
    by_hand = place("--object-db", bar, "--env-db", tray, "--env-pose", TRAY_POSE)
    assert len(by_hand) == 3
    assert place("--object-db", bar, "--scene", DEMO_SCENE, "--fixture", "tray") == by_hand          # built from its mesh
    assert place("--object-db", bar, "--env-db", tray, "--scene", DEMO_SCENE, "--fixture", "tray") == by_hand


def test_a_scene_that_names_the_fixtures_database(dbs, tmp_path):
    bar, tray, groove = dbs
    text = DEMO_SCENE.read_text().replace('"../', f'"{DEMO_SCENE.parent.parent}/')
    scene = tmp_path / "scene.toml"
    scene.write_text(text.replace('mesh = "' + str(OBJECTS) + '/fixtures/tray.stl"',
                                  'mesh = "' + str(OBJECTS) + f'/fixtures/tray.stl"\ndb = "{tray}"'))
    assert f'db = "{tray}"' in scene.read_text()
    assert place("--object-db", bar, "--scene", scene, "--fixture", "tray") == \
        place("--object-db", bar, "--env-db", tray, "--env-pose", TRAY_POSE)
    scene.write_text(scene.read_text().replace(f'db = "{tray}"', f'db = "{groove}"'))
    assert_input_error(run_cli("plan-place", "--object-db", bar, "--scene", scene, "--fixture", "tray", "--point",
                               "0,0,0.01"), "fixture 'tray' db", "v_groove.stl", "tray.stl")


def test_wrong_combinations_exit_2(dbs):
    bar, tray, groove = dbs
    base = ("plan-place", "--object-db", bar, "--point", "0,0,0.01")
    assert_input_error(run_cli(*base, "--scene", DEMO_SCENE, "--fixture", "trays"), "--fixture 'trays'",
                       "'table'", "'tray'")
    assert_input_error(run_cli(*base, "--fixture", "tray"), "--scene SCENE.toml and --fixture NAME")
    assert_input_error(run_cli(*base, "--scene", DEMO_SCENE), "--scene SCENE.toml and --fixture NAME")
    assert_input_error(run_cli(*base, "--scene", DEMO_SCENE, "--fixture", "tray", "--env-pose", TRAY_POSE),
                       "--env-pose and --fixture")
    assert_input_error(run_cli(*base, "--env-db", groove, "--scene", DEMO_SCENE, "--fixture", "tray"),
                       "--env-db", "v_groove.stl", "fixture 'tray'")
    assert_input_error(run_cli(*base), "--env-db ENV.h5", "--fixture NAME")

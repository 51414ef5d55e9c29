"""One friction range for every input that sets it (issue 24): `--params` ([contact] friction), plan-place's and
check's --friction, through the CLI as a user calls them. A value outside [0, 10] is refused by each, exit 2 with one
line naming the flag (or key) and the range; the edges are accepted by each (0: a frictionless rest, held by geometry)."""

import json

import numpy as np
import pytest

from check_motion_plan import box_cell
from conftest import OBJECTS, assert_input_error, bar_and_tray, run_cli
from test_check_claims import box_plan, on_table

from dualarm_cli.params import RANGES, ContactParams

RANGE = str(RANGES[ContactParams]["friction"])   # ">= 0 and <= 10"
OUTSIDE = ["-0.5", "-1e-9", "10.5", "1e300"]


@pytest.fixture(scope="module")
def dbs(tmp_path_factory, small_params):
    return bar_and_tray(tmp_path_factory, small_params)


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("friction_plan")
    path = folder / "plan.json"
    path.write_text(json.dumps(box_plan(box_cell(folder), on_table(np.eye(3), 0.55, -0.15, 0.0))))
    return path


def test_the_range_is_the_one_of_params():
    assert RANGE == ">= 0 and <= 10"


@pytest.mark.parametrize("value", OUTSIDE)
def test_params_friction_outside_the_range(tmp_path, value):
    params = tmp_path / "params.toml"
    params.write_text(f"[contact]\nfriction = {float(value)!r}\n")
    result = run_cli("build-db", "--environment", OBJECTS / "fixtures" / "tray.stl", "--params", params,
                     "--out", tmp_path / "tray.h5")
    assert_input_error(result, "friction", RANGE)
    assert not (tmp_path / "tray.h5").exists()


@pytest.mark.parametrize("value", OUTSIDE)
def test_plan_place_friction_outside_the_range(dbs, value):
    bar, tray = dbs
    result = run_cli("plan-place", "--object-db", bar, "--env-db", tray, "--point", "0,0,0.01", "--friction", value)
    assert_input_error(result, "--friction", RANGE)
    assert result.stdout == ""


@pytest.mark.parametrize("value", OUTSIDE)
def test_check_friction_outside_the_range(plan_file, value):
    assert_input_error(run_cli("check", plan_file, "--friction", value), "--friction", RANGE)


def test_the_edge_of_the_range_is_accepted_by_each(tmp_path, dbs, plan_file):
    params = tmp_path / "params.toml"
    params.write_text("[contact]\nfriction = 10.0\n")
    built = run_cli("build-db", "--environment", OBJECTS / "fixtures" / "tray.stl", "--params", params,
                    "--out", tmp_path / "tray.h5")
    assert built.returncode == 0, built.stderr
    bar, tray = dbs
    placed = run_cli("plan-place", "--object-db", bar, "--env-db", tray, "--point", "0,0,0.01", "--friction", "10",
                     "--top", "1")
    assert placed.returncode == 0, placed.stderr
    assert json.loads(placed.stdout.splitlines()[0])["contact_params"]["friction"] == 10.0
    checked = run_cli("check", plan_file, "--friction", "10")
    assert checked.returncode == 0, checked.stdout
    frictionless = run_cli("plan-place", "--object-db", bar, "--env-db", tray, "--point", "0,0,0.01", "--friction", "0",
                           "--top", "1")
    assert frictionless.returncode == 0, frictionless.stderr
    assert json.loads(frictionless.stdout.splitlines()[0])["contact_params"]["friction"] == 0.0

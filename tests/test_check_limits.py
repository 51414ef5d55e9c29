"""`dualarm check` judges contact with the user's limits (issue 24, "a plan vouches for itself"): a plan that
claims a looser sink allowance, friction or band than the user's is judged with the user's, and a note names the
claim; `--friction`, `--sink-allowance` and `--band` set the limits."""

import json

import numpy as np
import pytest

from check_motion_plan import box_cell
from conftest import assert_input_error, run_cli
from test_check_claims import box_plan, on_table


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    return box_cell(tmp_path_factory.mktemp("box"))


def check(tmp_path, plan, *flags):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan))
    r = run_cli("check", path, *flags)
    assert r.returncode in (0, 1), r.stderr
    return r.returncode, json.loads(r.stdout)


def test_a_plan_that_claims_a_deeper_sink_is_judged_with_the_users_allowance(box, tmp_path):
    sunk = box_plan(box, on_table(np.eye(3), 0.55, -0.15, -0.003))     # the box 3 mm into the table at the goal
    sunk["contact_params"] = {"friction": 0.5, "sink_allowance": 0.004, "band": 0.0002}   # and claims 4 mm is fine
    code, report = check(tmp_path, sunk)
    assert code == 1 and report["contact_params"]["sink_allowance"] == 0.002
    failure = next(f for f in report["failures"] if f["claim"] == "object_fixture_collision")
    assert failure["step"] == 1 and "3.000 mm" in failure["detail"] and "2 mm allowance" in failure["detail"]
    assert any("claims sink_allowance 0.004, looser than the 0.002" in n and "--sink-allowance 0.004" in n
               for n in report["notes"])
    code, report = check(tmp_path, sunk, "--sink-allowance", "0.004")   # the user accepts the claim
    assert code == 0 and report["contact_params"]["sink_allowance"] == 0.004, report["failures"]
    assert not any("looser" in n for n in report["notes"])
    code, report = check(tmp_path, sunk, "--sink-allowance", "0.01")    # a looser user: the plan's tighter claim holds
    assert code == 0 and report["contact_params"]["sink_allowance"] == 0.004


def test_a_tighter_user_limit_fails_a_plan_its_own_claims_pass(box, tmp_path):
    plan = box_plan(box, on_table(np.eye(3), 0.55, -0.15, -0.0015))    # 1.5 mm in: within the default 2 mm
    plan.pop("contact_params")
    assert check(tmp_path, plan)[0] == 0
    code, report = check(tmp_path, plan, "--sink-allowance", "0.001")
    assert code == 1 and any(f["claim"] == "object_fixture_collision" for f in report["failures"])
    assert any("--sink-allowance 0.001" in n for n in report["notes"])   # no contact_params: the note says the limits


def test_a_plan_that_claims_more_friction(box, tmp_path):
    plan = box_plan(box, on_table(np.eye(3), 0.55, -0.15, 0.0))
    plan["contact_params"] = {"friction": 2.0, "sink_allowance": 0.002, "band": 0.001}
    code, report = check(tmp_path, plan)
    assert report["contact_params"] == {"friction": 0.5, "sink_allowance": 0.002, "band": 0.0002}
    assert sum("looser than" in n for n in report["notes"]) == 2     # friction and band
    assert code == 0


@pytest.mark.parametrize("flag, value", [("--sink-allowance", "0.06"), ("--sink-allowance", "nan"),
                                         ("--friction", "-1"), ("--friction", "inf"), ("--band", "0")])
def test_contact_flags_out_of_the_contracts_limits(box, tmp_path, flag, value):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(box_plan(box, on_table(np.eye(3), 0.55, -0.15, 0.0))))
    assert_input_error(run_cli("check", path, flag, value), flag, "must be a number", "<=")

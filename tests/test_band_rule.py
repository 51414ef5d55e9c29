"""The band rule (docs/contract.md, "Contact parameters"): the planner and `dualarm check` agree at the band's edge.

The README's lying cylinder (radius 15 mm) is put with its lowest point the band (0.2 mm) above the demo
table, and 1e-7 m below and above that: plan-pickplace plans the first two and refuses the third ("does not
touch"); `dualarm check` calls the first two plans valid and the edge plan lifted by 1e-7 m invalid. The
heights come from the mesh's own vertices (float32 in the STL), not from the nominal radius.
"""

import copy
import json

import numpy as np
import pytest
import trimesh

from conftest import DEMO_SCENE, TABLE_TOP

BAND = 0.0002     # m, the default
START = (0.5, 0.12)
GOAL = (0.5, -0.12)


@pytest.fixture(scope="module")
def cylinder(tmp_path_factory, small_params):
    from conftest import run_cli

    out = tmp_path_factory.mktemp("band")
    mesh = trimesh.creation.cylinder(radius=0.015, height=0.06)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    stl, db = out / "cyl.stl", out / "cyl.h5"
    mesh.export(stl)
    built = run_cli("build-db", "--object", stl, "--out", db, "--params", small_params, "--workers", "1")
    assert built.returncode == 0, built.stderr
    lowest = float(trimesh.load(stl, force="mesh").vertices[:, 2].min())   # as the STL stores it
    return db, lowest


def pose_at(xy, lowest, gap):
    """The lying cylinder's pose string with its lowest vertex ``gap`` m above the demo table's top."""
    return f"{xy[0]},{xy[1]},{TABLE_TOP - lowest + gap!r},0,0,0,1"


def plan(dualarm, db, lowest, goal_gap):
    return dualarm("plan-pickplace", "--postures-only", "--object-db", db, "--scene", DEMO_SCENE,
                   "--start", pose_at(START, lowest, BAND), "--goal", pose_at(GOAL, lowest, goal_gap), "--workers", "1")


def test_a_goal_at_the_band_and_1e7_inside_is_planned_and_checks(cylinder, dualarm):
    db, lowest = cylinder
    for gap in (BAND, BAND - 1e-7):
        planned = plan(dualarm, db, lowest, gap)
        assert planned.returncode == 0, (gap, planned.stdout[:2000], planned.stderr)
        check = dualarm("check", "-", "--scene", DEMO_SCENE, input=planned.stdout)
        assert check.returncode == 0, (gap, check.stdout[:2000])
        assert json.loads(check.stdout)["status"] == "valid"


def test_a_goal_1e7_past_the_band_is_refused_by_both(cylinder, dualarm):
    db, lowest = cylinder
    planned = plan(dualarm, db, lowest, BAND + 1e-7)
    assert planned.returncode == 1, planned.stdout[:2000]
    reason = json.loads(planned.stdout)["reason"]
    assert "goal" in reason and "does not touch" in reason, reason
    # the edge plan with its goal (and the place step's object) lifted by 1e-7 m: the checker refuses it too
    edge = plan(dualarm, db, lowest, BAND)
    assert edge.returncode == 0, edge.stderr
    doc = json.loads(edge.stdout)
    lifted = copy.deepcopy(doc)
    lifted["goal"]["xyz"][2] += 1e-7
    for step in lifted["steps"]:
        if step["object_pose"] == doc["goal"]:
            step["object_pose"] = lifted["goal"]
    check = dualarm("check", "-", "--scene", DEMO_SCENE, input=json.dumps(lifted))
    assert check.returncode == 1, check.stdout[:2000]
    failures = json.loads(check.stdout)["failures"]
    assert [f["claim"] for f in failures] == ["stable"], failures
    assert "does not touch" in failures[0]["detail"] and "band 0.2 mm" in failures[0]["detail"]

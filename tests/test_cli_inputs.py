"""Files that are not what a command expects exit 2 with one `Error:` line, never a traceback."""

import pytest


def _one_error_line(result, *words):
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: ") and "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0]


def test_a_plan_that_is_not_utf8(dualarm, tmp_path):
    plan = tmp_path / "plan.json"
    plan.write_bytes(b"\xff\xfe{")
    _one_error_line(dualarm("check", plan), "plan.json", "UTF-8")
    _one_error_line(dualarm("show", plan, "--out", tmp_path / "p.png"), "plan.json")


@pytest.mark.parametrize("content", [b"\xff\n", b'{"pose": {"xyz": [0, 0, 0], "quat_xyzw": [0, 0, 0, 1]}, '
                                              b'"contact_points": [[1, 2]]}\n'])
def test_placements_that_are_not_plan_place_output(dualarm, tmp_path, content, small_params):
    import trimesh

    placements = tmp_path / "place.jsonl"
    placements.write_bytes(content)
    mesh = tmp_path / "box.stl"
    trimesh.creation.box(extents=(0.02, 0.04, 0.1)).export(mesh)
    obj, env = tmp_path / "box.h5", tmp_path / "box_env.h5"
    assert dualarm("build-db", "--object", mesh, "--params", small_params, "--out", obj).returncode == 0
    assert dualarm("build-db", "--environment", mesh, "--out", env).returncode == 0
    _one_error_line(dualarm("show", "--placements", placements, "--object-db", obj, "--env-db", env,
                            "--out", tmp_path / "p.png"), "place.jsonl")

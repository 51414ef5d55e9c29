"""Scene files: parsing into records, path resolution, every malformed input, and the demo cell's layout."""

from pathlib import Path

import numpy as np
import pytest
import trimesh

from dualarm_cli.errors import InputError
from dualarm_cli.io.scene import load_scene
from dualarm_cli.poses import transform_points
from conftest import DEMO_SCENE, ROOT

TABLE_LINE = 'pose = { xyz = [0.8, 0.0, -0.18], quat_xyzw = [0.0, 0.0, 0.0, 1.0] }'


def write_scene(folder: Path, text: str) -> Path:
    """A scene file in ``folder/cell/`` next to a mesh file ``folder/box.stl`` (``../box.stl`` from the scene)."""
    (folder / "cell").mkdir(exist_ok=True)
    trimesh.creation.box((0.1, 0.1, 0.1)).export(folder / "box.stl")
    path = folder / "cell" / "scene.toml"
    path.write_text(text)
    return path


def fixture_block(name="a", mesh="../box.stl", pose=TABLE_LINE, extra=""):
    return f'[[fixture]]\nname = "{name}"\nmesh = "{mesh}"\n{pose}\n{extra}\n'


def test_scene_records_resolve_paths_against_the_scene_file(tmp_path):
    path = write_scene(tmp_path, 'robot = "baxter"\n'
                       + fixture_block("a", extra='db = "../dbs/a.h5"')
                       + fixture_block("b", pose='pose = { xyz = [1, 2, 3], quat_xyzw = [0, 0, 0.7071068, 0.7071068] }',
                                       extra="scale = 0.001"))
    scene = load_scene(path)
    assert scene.path == path.resolve() and scene.robot == "baxter"
    a, b = scene.fixtures
    assert (a.name, b.name) == ("a", "b")
    assert a.mesh == (tmp_path / "box.stl").resolve() and a.mesh.is_absolute()
    assert a.db == (tmp_path / "dbs" / "a.h5").resolve() and b.db is None
    assert (a.scale, b.scale) == (1.0, 0.001)
    # a quarter turn about z takes the fixture's x axis to the world's y axis, then translates
    np.testing.assert_allclose(transform_points(b.T_world_fixture, np.array([[1.0, 0, 0]])), [[1, 3, 3]], atol=1e-6)
    with pytest.raises(ValueError):
        a.T_world_fixture[0, 3] = 5.0   # the records are immutable, arrays included


def test_robot_path_is_relative_to_the_scene_file(tmp_path):
    robot = tmp_path / "my_robot.toml"
    robot.write_text((ROOT / "robots" / "baxter.toml").read_text())
    path = write_scene(tmp_path, 'robot = "../my_robot.toml"\n' + fixture_block())
    assert load_scene(path).robot == str(robot.resolve())


def test_robot_defaults_to_baxter(tmp_path):
    assert load_scene(write_scene(tmp_path, fixture_block())).robot == "baxter"


BAD_SCENES = {
    "bad TOML": ('robot = "baxter"\n[[fixture]\nname = "a"', "malformed TOML"),
    "unknown robot": ('robot = "nobody"\n' + fixture_block(), "no robot description"),
    "missing robot file": ('robot = "../none.toml"\n' + fixture_block(), "no robot description"),
    "fixture not an array": ('[fixture]\nname = "a"\n', "[[fixture]]"),
    "unknown top-level key": ('robots = "baxter"\n', "unknown key"),
    "missing name": ('[[fixture]]\nmesh = "../box.stl"\n' + TABLE_LINE, "fixture #1: needs a name"),
    "missing mesh": ('[[fixture]]\nname = "a"\n' + TABLE_LINE, "fixture 'a': lacks 'mesh'"),
    "missing pose": ('[[fixture]]\nname = "a"\nmesh = "../box.stl"\n', "fixture 'a': lacks 'pose'"),
    "mesh file missing": (fixture_block(mesh="box.stl"), "fixture 'a': mesh 'box.stl' resolves to"),
    "mesh is a folder": (fixture_block(mesh="."), "is a directory"),
    "pose without quaternion": (fixture_block(pose="pose = { xyz = [0, 0, 0] }"), "fixture 'a': pose"),
    "pose with 2 numbers": (fixture_block(pose="pose = { xyz = [0, 0], quat_xyzw = [0, 0, 0, 1] }"), "expected 3 numbers"),
    "non-unit quaternion": (fixture_block(pose="pose = { xyz = [0, 0, 0], quat_xyzw = [0, 0, 0, 2] }"), "unit quaternion"),
    "NaN in pose": (fixture_block(pose="pose = { xyz = [nan, 0, 0], quat_xyzw = [0, 0, 0, 1] }"), "NaN"),
    "negative scale": (fixture_block(extra="scale = -1.0"), "fixture 'a': scale = -1.0"),
    "text scale": (fixture_block(extra='scale = "mm"'), "give a positive number"),
    "db not a string": (fixture_block(extra="db = 3"), "fixture 'a': db = 3"),
    "misspelt key": (fixture_block(extra='meshh = "x"'), "unknown key(s) 'meshh'"),
    "duplicate name": (fixture_block("t") + fixture_block("t"), "'t' is used 2 times"),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_malformed_scene_raises_input_error_naming_file_and_fix(tmp_path, case):
    text, fragment = BAD_SCENES[case]
    path = write_scene(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_scene(path)
    message = str(info.value)
    assert str(path.resolve()) in message
    assert fragment in message


def test_missing_scene_file_raises_input_error(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_scene(tmp_path / "nowhere.toml")


def footprint(fixture) -> tuple[np.ndarray, np.ndarray]:
    """World-frame bounding box (lo, hi) of a fixture's mesh."""
    mesh = trimesh.load(str(fixture.mesh), force="mesh")
    points = transform_points(fixture.T_world_fixture, mesh.vertices * fixture.scale)
    return points.min(axis=0), points.max(axis=0)


def test_demo_scene_fixtures_stand_on_the_table_without_overlapping():
    scene = load_scene(DEMO_SCENE)
    assert scene.robot == "baxter"
    fixtures = {f.name: f for f in scene.fixtures}
    assert sorted(fixtures) == ["cup_holder", "shelf", "slot_holder", "table", "tray", "v_groove"]
    table_lo, table_hi = footprint(fixtures.pop("table"))
    assert -0.20 <= table_hi[2] <= -0.15 and table_lo[0] >= 0.35 and table_hi[0] <= 1.25
    boxes = {name: footprint(f) for name, f in fixtures.items()}
    for name, (lo, hi) in boxes.items():
        assert lo[2] == pytest.approx(table_hi[2], abs=1e-6), name          # resting on the top
        assert np.all(lo[:2] >= table_lo[:2]) and np.all(hi[:2] <= table_hi[:2]), name
    names = sorted(boxes)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            (alo, ahi), (blo, bhi) = boxes[a], boxes[b]
            assert np.any((ahi[:2] < blo[:2]) | (bhi[:2] < alo[:2])), f"{a} overlaps {b}"
    # a fixture only the left arm reaches, and free table on the far right for start poses
    assert boxes["tray"][0][1] >= 0.5
    assert all(lo[1] > -0.45 for lo, _ in boxes.values())

"""`dualarm show` of a plan's motion: the animated GLB (checked as glTF 2.0 and against pinocchio
FK computed here) and `--filmstrip N`."""

from __future__ import annotations

import json
import struct
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from dualarm_cli.render.robot_meshes import ROBOT_RGB
from dualarm_cli.render.scene import OBJECT_RGB
from dualarm_cli.render.show import PlanFile

sys.path.insert(0, str(Path(__file__).parent))
from motion_plan import with_interpolated_motion  # noqa: E402
from render_plan import T_OBJECT_TOOL, hand_built_plan  # noqa: E402
from conftest import assert_input_error  # noqa: E402
from test_render import assert_picture, colour_pixels  # noqa: E402

ROWS = 6                     # rows a segment of the test motion
COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
DTYPES = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    """The hand-built plan without and with an interpolated motion (4 segments of ROWS rows)."""
    tmp = tmp_path_factory.mktemp("motion")
    still = hand_built_plan(tmp / "plan.json")
    return still, with_interpolated_motion(still, tmp / "motion.json", rows=ROWS)


def parse_glb(path: Path) -> tuple[dict, bytes]:
    """The JSON and BIN chunks of a GLB, checking the container (glTF 2.0, section 4.4)."""
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<3I", data)
    assert (magic, version, length) == (0x46546C67, 2, len(data))
    json_length, json_type = struct.unpack_from("<2I", data, 12)
    assert json_type == 0x4E4F534A and json_length % 4 == 0
    tree = json.loads(data[20:20 + json_length])
    offset = 20 + json_length
    bin_length, bin_type = struct.unpack_from("<2I", data, offset)
    assert bin_type == 0x004E4942 and bin_length % 4 == 0 and offset + 8 + bin_length == length
    return tree, data[offset + 8:offset + 8 + bin_length]


def read_accessor(tree: dict, binary: bytes, index: int) -> np.ndarray:
    """An accessor's data (count, components) as floats, checking it fits in its buffer view and
    the view in the buffer, and that its min/max (where given) are those of its data."""
    accessor = tree["accessors"][index]
    assert 0 <= accessor["bufferView"] < len(tree["bufferViews"])
    view = tree["bufferViews"][accessor["bufferView"]]
    assert view["buffer"] == 0 and view["byteOffset"] + view["byteLength"] <= tree["buffers"][0]["byteLength"]
    assert tree["buffers"][0]["byteLength"] <= len(binary)
    dtype, width = np.dtype(DTYPES[accessor["componentType"]]), COMPONENTS[accessor["type"]]
    start = view["byteOffset"] + accessor.get("byteOffset", 0)
    assert start % dtype.itemsize == 0
    assert accessor.get("byteOffset", 0) + dtype.itemsize * width * accessor["count"] <= view["byteLength"]
    values = np.frombuffer(binary, dtype, width * accessor["count"], start).reshape(-1, width).astype(float)
    for key, reduce in (("min", np.min), ("max", np.max)):
        if key in accessor:
            assert np.allclose(accessor[key], reduce(values, axis=0), rtol=0, atol=0), (index, key)
    return values


def trs(translation, rotation) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(rotation).as_matrix()
    T[:3, 3] = translation
    return T


def node_local(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"]).reshape(4, 4).T
    return trs(node.get("translation", [0, 0, 0]), node.get("rotation", [0, 0, 0, 1]))


def test_animated_glb_is_valid_gltf_and_its_links_follow_pinocchio_fk(dualarm, tmp_path, plans):
    _, motion_file = plans
    result = dualarm("show", motion_file, "--glb", tmp_path / "m.glb")
    assert result.returncode == 0, result.stderr
    plan = json.loads(motion_file.read_text())
    motion = plan["motion"]
    segments = motion["segments"]
    keyframes = len(segments) * ROWS - (len(segments) - 1)   # each segment repeats the row that ended the last
    assert json.loads(result.stdout)["animation"]["keyframes"] == keyframes

    tree, binary = parse_glb(tmp_path / "m.glb")
    nodes = tree["nodes"]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    assert all(0 <= c < len(nodes) for n in nodes for c in n.get("children", []))
    for accessor in range(len(tree["accessors"])):
        read_accessor(tree, binary, accessor)
    (animation,) = tree["animations"]
    samplers, channels = animation["samplers"], animation["channels"]
    tracks = {}
    for channel in channels:
        sampler = samplers[channel["sampler"]]
        assert sampler["interpolation"] == "LINEAR"
        times = read_accessor(tree, binary, sampler["input"])[:, 0]
        accessor = tree["accessors"][sampler["input"]]
        assert accessor["type"] == "SCALAR" and accessor["componentType"] == 5126
        assert accessor["min"] == [times.min()] and accessor["max"] == [times.max()]   # required for inputs
        assert np.all(np.diff(times) > 0) and len(times) == keyframes
        values = read_accessor(tree, binary, sampler["output"])
        assert len(values) == len(times)
        node, path = channel["target"]["node"], channel["target"]["path"]
        assert 0 <= node < len(nodes) and "matrix" not in nodes[node]
        assert (path, values.shape[1]) in (("translation", 3), ("rotation", 4))
        tracks.setdefault(node, {})[path] = values
    assert all(set(t) == {"translation", "rotation"} for t in tracks.values())
    assert all(np.allclose(np.linalg.norm(t["rotation"], axis=1), 1.0, atol=1e-6) for t in tracks.values())
    for mesh in tree["meshes"]:   # every primitive's accessors exist, positions with their bounds
        for primitive in mesh["primitives"]:
            assert all(0 <= a < len(tree["accessors"]) for a in primitive["attributes"].values())
            assert "min" in tree["accessors"][primitive["attributes"]["POSITION"]]
    expected_times = np.unique(np.concatenate([s["t"] for s in segments]))
    assert np.allclose(times, expected_times, atol=1e-6)

    def world(node: int, k: int) -> np.ndarray:
        local = trs(tracks[node]["translation"][k], tracks[node]["rotation"][k]) if node in tracks \
            else node_local(nodes[node])
        return world(parent[node], k) @ local if node in parent else local

    # pinocchio, here: the geometry placements of the URDF at a row of the motion
    model = pin.buildModelFromUrdf(plan["robot"]["urdf"])
    geometry = pin.buildGeomFromUrdf(model, plan["robot"]["urdf"], pin.COLLISION,
                                     package_dirs=plan["robot"]["package_dirs"])
    data, geometry_data = model.createData(), geometry.createData()
    by_name = {n["name"].rsplit("/robot/", 1)[-1]: i for i, n in enumerate(nodes) if "/robot/" in n.get("name", "")}
    object_node = next(i for i, n in enumerate(nodes) if n.get("name", "").endswith("/object"))
    assert object_node in tracks and set(by_name.values()) <= set(tracks)
    assert set(by_name) == {g.name for g in geometry.geometryObjects}    # every link's geometry is animated
    rows = [(seg, row) for i, seg in enumerate(segments) for row in range(1 if i else 0, ROWS)]
    for k in (0, ROWS + 2, 2 * ROWS + 1, keyframes - 1):    # transit, transfer (right), transfer (left), retreat
        segment, row = rows[k]
        q = pin.neutral(model)
        for name, value in zip(motion["joint_names"], segment["q"][row]):
            q[model.idx_qs[model.getJointId(name)]] = value
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geometry, geometry_data)
        pin.updateFramePlacements(model, data)
        moved = False
        for name in by_name:
            T_world_geometry = geometry_data.oMg[geometry.getGeometryId(name)].homogeneous
            assert np.allclose(world(by_name[name], k), T_world_geometry, atol=1e-5), (k, name)
            moved |= not np.allclose(world(by_name[name], k), world(by_name[name], 0), atol=1e-3)
        assert moved or k in (0, keyframes - 1)   # the motion starts and ends at home
        if segment["holding"]:
            side = next(iter(segment["holding"]))
            T_world_tool = data.oMf[model.getFrameId(plan["robot"]["tool_frames"][side])].homogeneous
            T_world_object = T_world_tool @ np.linalg.inv(T_OBJECT_TOOL)
        else:
            pose = segment["object_pose"]
            T_world_object = trs(pose["xyz"], pose["quat_xyzw"])
        assert np.allclose(world(object_node, k), T_world_object, atol=1e-5), k


def test_a_plan_without_motion_keeps_its_still_glb(dualarm, tmp_path, plans):
    still, _ = plans
    result = dualarm("show", still, "--glb", tmp_path / "s.glb")
    assert result.returncode == 0, result.stderr
    assert "animation" not in json.loads(result.stdout)
    tree, _ = parse_glb(tmp_path / "s.glb")
    assert "animations" not in tree


def test_filmstrip_draws_n_frames_evenly_spaced_with_the_object_in_the_hand(dualarm, tmp_path, plans):
    still, motion_file = plans
    result = dualarm("show", motion_file, "--filmstrip", 5, "--out", tmp_path / "f.png", "--width", 800,
                     "--height", 450)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["panels"] == 5
    assert_picture(tmp_path / "f.png", (800, 450))
    assert colour_pixels(tmp_path / "f.png", OBJECT_RGB) > 5 * 10
    assert colour_pixels(tmp_path / "f.png", ROBOT_RGB) > 5 * 1000
    assert matplotlib.image.imread(tmp_path / "f.png").shape[:2] == (450, 800)

    plan = json.loads(motion_file.read_text())
    segments = plan["motion"]["segments"]
    end = segments[-1]["t"][-1]
    picture = PlanFile(motion_file).filmstrip(7)
    times = np.linspace(0.0, end, 7)
    kinds = [next(s["kind"] for s in reversed(segments) if s["t"][0] <= t) for t in times]
    assert [p.title.split(" (")[0] for p in picture.panels] == [f"{t:.2f} s: {k}" for t, k in zip(times, kinds)]
    # a frame between rows of the right arm's transfer: the object where FK of the interpolated row puts the tool
    model = pin.buildModelFromUrdf(plan["robot"]["urdf"])
    data = model.createData()
    index = 2                     # 0.33 s: between two rows of the right arm's transfer (0.25 s to 0.5 s)
    t = times[index]
    segment = next(s for s in reversed(segments) if s["t"][0] <= t)
    assert segment["kind"] == "transfer" and list(segment["holding"]) == ["right"]
    row = [np.interp(t, segment["t"], column) for column in np.array(segment["q"]).T]
    q = pin.neutral(model)
    for name, value in zip(plan["motion"]["joint_names"], row):
        q[model.idx_qs[model.getJointId(name)]] = value
    pin.framesForwardKinematics(model, data, q)
    T_world_tool = data.oMf[model.getFrameId(plan["robot"]["tool_frames"]["right"])].homogeneous
    (obj,) = [p for p in picture.panels[index].parts if p.role == "object"]
    assert np.allclose(obj.T_world_part, T_world_tool @ np.linalg.inv(T_OBJECT_TOOL), atol=1e-9)


def test_a_plan_motion_output_animates_and_films_the_robot_alone(dualarm, tmp_path, plans):
    _, motion_file = plans
    plan = json.loads(motion_file.read_text())
    transit = [dict(s, kind="transit", holding={}) for s in plan["motion"]["segments"]]
    for s in transit:
        s.pop("object_pose", None)
    output = {"status": "ok", "robot": plan["robot"], "scene": plan["scene"],
              "motion": {"joint_names": plan["motion"]["joint_names"], "segments": transit}}
    (tmp_path / "pm.json").write_text(json.dumps(output))
    result = dualarm("show", tmp_path / "pm.json", "--glb", tmp_path / "pm.glb", "--out", tmp_path / "pm.png",
                     "--filmstrip", 3, "--width", 640, "--height", 360)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["panels"] == 3
    assert colour_pixels(tmp_path / "pm.png", OBJECT_RGB) == 0
    tree, _ = parse_glb(tmp_path / "pm.glb")
    assert not any(n.get("name", "").endswith("/object") for n in tree["nodes"])
    assert len(tree["animations"][0]["channels"]) == 2 * sum("/robot/" in n.get("name", "") for n in tree["nodes"])
    still = PlanFile(tmp_path / "pm.json").still()      # without --filmstrip: the start and each segment's end
    assert [p.title for p in still.panels] == [f"{t:.2f} s: transit" for t in (0.0, 0.25, 0.5, 0.75, 1.0)]


def test_a_pause_between_segments_keeps_both_rows_as_keyframes(tmp_path, plans):
    still, _ = plans
    paused = with_interpolated_motion(still, tmp_path / "paused.json", rows=ROWS, pause=0.5)
    posed = PlanFile(paused).motion
    times, owners, _ = posed.keyframes()
    assert len(times) == 4 * ROWS and np.all(np.diff(times) > 0)
    assert np.isclose(times[-1], 4 * (ROWS - 1) * 0.05 + 3 * 0.5)
    assert list(np.bincount(owners)) == [ROWS] * 4
    paused_parts, segment = posed.parts_at(float(times[ROWS - 1]) + 0.25)     # in the pause: the last row held
    assert segment.kind == "transit"
    for a, b in zip(paused_parts, posed.parts_at(float(times[ROWS - 1]))[0]):
        assert np.allclose(a.T_world_part, b.T_world_part)


def test_filmstrip_needs_a_motion_and_a_png(dualarm, tmp_path, plans):
    still, motion_file = plans
    assert_input_error(dualarm("show", still, "--filmstrip", 4, "--out", tmp_path / "x.png"),
                       "'motion'", "without --postures-only")
    assert_input_error(dualarm("show", motion_file, "--filmstrip", 4, "--glb", tmp_path / "x.glb"), "--out")
    assert_input_error(dualarm("show", motion_file, "--filmstrip", 0, "--out", tmp_path / "x.png"), "--filmstrip 0")
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "x.glb").exists()


def test_a_malformed_motion_is_named(dualarm, tmp_path, plans):
    _, motion_file = plans
    plan = json.loads(motion_file.read_text())
    plan["motion"]["segments"][1]["t"] = [0.0] * ROWS
    (tmp_path / "bad.json").write_text(json.dumps(plan))
    assert_input_error(dualarm("show", tmp_path / "bad.json", "--glb", tmp_path / "x.glb"),
                       "motion.segments[1].t", "rise strictly")
    plan = json.loads(motion_file.read_text())
    plan["motion"]["segments"][0]["q"][2] = plan["motion"]["segments"][0]["q"][2][:-1]
    (tmp_path / "bad.json").write_text(json.dumps(plan))
    assert_input_error(dualarm("show", tmp_path / "bad.json", "--glb", tmp_path / "x.glb"), "motion.segments[0].q[2]")


def test_the_object_is_taken_from_its_rest_and_set_down_without_a_jump(tmp_path):
    """On the checker's valid pick-and-place motion (IK-built): the GLB's object track rests, rides in the
    hand and rests again, its pose continuous across the grasp/lift and place/release boundaries."""
    from check_motion_plan import MotionPlan

    made = MotionPlan(tmp_path)
    (tmp_path / "plan.json").write_text(json.dumps(made.json))
    posed = PlanFile(tmp_path / "plan.json").motion
    animation = posed.animated("motion").animation
    _, owners, _ = posed.keyframes()
    kinds = [posed.motion.segments[i].kind for i in owners]
    T = animation.tracks["object"]
    segments = posed.motion.segments
    for i, (before, after) in enumerate(zip(segments[:-1], segments[1:])):
        q = posed.robot.configurations(posed.motion.joint_names, after.q[:1], "row")[0]   # the boundary row
        T_before, T_after = posed.object_pose(before, q), posed.object_pose(after, q)
        assert np.linalg.norm(T_before[:3, 3] - T_after[:3, 3]) < 1e-3, (before.kind, after.kind)
    step = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1)
    assert step.max() < 0.02                             # no jump anywhere: at most 2 cm a 0.05 s row
    rest = made.json["start"]
    assert np.allclose(T[0, :3, 3], rest["xyz"]) and np.allclose(T[kinds.index("lift") - 1, :3, 3], rest["xyz"])
    top = kinds.index("transfer")
    assert T[top, 2, 3] - rest["xyz"][2] == pytest.approx(0.10, abs=1e-3)    # lifted by the plan's 10 cm
    assert np.allclose(T[-1, :3, 3], made.json["goal"]["xyz"])

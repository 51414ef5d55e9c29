"""`dualarm show`: pictures and GLB files of databases, placements and plans; the rasterizer under them."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from dualarm_cli.builder import build_environment_database, build_object_database
from dualarm_cli.db.hdf5 import Database, write_database
from dualarm_cli.errors import InputError
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.params import RenderParams
from dualarm_cli.poses import pose_to_json
from dualarm_cli.render.camera import fit_camera
from dualarm_cli.render.draw import shade_and_rasterize
from dualarm_cli.render.raster import rasterize
from dualarm_cli.render.records import Panel, PlacedMesh
from dualarm_cli.render.robot_meshes import ROBOT_RGB, RobotMeshes
from dualarm_cli.render.scene import FIXTURE_RGB, GRASP_RGB, OBJECT_RGB, cluster_colours
from conftest import OBJECTS, assert_input_error

sys.path.insert(0, str(Path(__file__).parent))
from render_plan import STEPS, hand_built_plan  # noqa: E402

SIZE = (800, 450)


def colour_pixels(png: Path, rgb, tolerance: float = 0.03) -> int:
    """Pixels of ``png`` that are ``rgb`` under some shade (same ratios between channels, not too dark)."""
    image = matplotlib.image.imread(png)[..., :3].reshape(-1, 3).astype(float)
    brightest = image.max(axis=1)
    lit = brightest > 0.15
    target = np.asarray(rgb) / max(rgb)
    return int(np.count_nonzero(np.all(np.abs(image[lit] / brightest[lit, None] - target) < tolerance, axis=1)))


def assert_picture(png: Path, size=SIZE):
    image = matplotlib.image.imread(png)
    assert image.shape[:2] == (size[1], size[0])
    assert np.ptp(image[..., :3].reshape(-1, 3), axis=0).max() > 0.5   # not a uniform picture


@pytest.fixture(scope="module")
def bar_db(tmp_path_factory, small_build_params) -> tuple[Path, Database]:
    """An object database of the bar for Baxter (the small build of conftest.py) and its path."""
    db = build_object_database(load_mesh(OBJECTS / "bar.stl"), load_robot_spec("baxter"),
                               params=small_build_params)
    return write_database(tmp_path_factory.mktemp("db") / "bar.h5", db), db


def write_environment_db(path: Path, mesh_file: Path) -> Path:
    return write_database(path, build_environment_database(load_mesh(mesh_file, max_extent=10.0)))


# ---- the rasterizer and the camera -------------------------------------------------------

def test_two_triangles_tile_a_square_without_cracks_and_the_nearer_one_wins():
    square = np.array([[[0, 0], [10, 0], [0, 10]], [[10, 0], [10, 10], [0, 10]]], dtype=float)
    raster = rasterize(square, np.array([[1.0] * 3, [2.0] * 3]), np.eye(3)[:2], 10, 10, np.ones(3))
    assert (raster.triangle >= 0).all()
    assert (raster.triangle == 0).sum() == 55 and (raster.triangle == 1).sum() == 45  # the diagonal goes to the nearer
    same = np.repeat(square[:1], 2, axis=0)
    for order in ([0, 1], [1, 0]):
        depth = np.array([[2.0] * 3, [1.0] * 3])[order]
        seen = rasterize(same, depth, np.eye(3)[:2], 10, 10, np.ones(3)).triangle
        assert set(np.unique(seen)) == {-1, int(np.argmin(depth[:, 0]))}


def test_covered_pixels_match_the_area_and_depth_is_the_plane():
    rng = np.random.default_rng(0)
    for _ in range(20):
        corners = rng.uniform(0, 200, (1, 3, 2))
        plane = rng.normal(size=3)
        depth = plane[0] * corners[0, :, 0] + plane[1] * corners[0, :, 1] + plane[2]
        raster = rasterize(corners, depth[None], np.zeros((1, 3)), 200, 200, np.ones(3))
        covered = raster.triangle == 0
        (ax, ay), (bx, by), (cx, cy) = corners[0]
        area = 0.5 * abs((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))
        perimeter = np.linalg.norm(corners[0] - np.roll(corners[0], 1, axis=0), axis=1).sum()
        assert abs(covered.sum() - area) <= 0.5 * perimeter + 1
        rows, cols = np.nonzero(covered)
        expected = plane[0] * (cols + 0.5) + plane[1] * (rows + 0.5) + plane[2]
        assert np.allclose(raster.depth[rows, cols], expected, atol=1e-3 * (1 + np.abs(expected).max()))


def test_fit_camera_frames_every_point_within_the_margin():
    rng = np.random.default_rng(1)
    points = rng.normal(size=(200, 3)) * [0.3, 1.0, 0.1] + [1.0, -2.0, 0.5]
    camera = fit_camera(points, np.array([1.0, -0.5, 0.7]), 640, 360, margin=0.1)
    xy, _ = camera.project(points)
    assert (xy[:, 0] >= 64 - 1e-6).all() and (xy[:, 0] <= 576 + 1e-6).all()
    assert (xy[:, 1] >= 36 - 1e-6).all() and (xy[:, 1] <= 324 + 1e-6).all()
    span = np.ptp(xy, axis=0)
    assert np.isclose(span[0], 512) or np.isclose(span[1], 288)   # tight along one side
    # the camera's right axis is horizontal: world up stays up in the picture
    assert abs(camera.R_world_camera[2, 0]) < 1e-12 and camera.R_world_camera[2, 1] > 0


def test_turning_the_scene_and_the_view_together_gives_the_same_picture():
    mesh = trimesh.load(OBJECTS / "l_bracket.stl")
    direction = np.array([1.0, -0.8, 0.9])
    R = Rotation.from_rotvec([0.0, 0.0, 0.7]).as_matrix()
    T = np.eye(4)
    T[:3, :3] = R
    pictures = []
    for T_world_part, view in ((np.eye(4), direction), (T, R @ direction)):
        part = PlacedMesh("bracket", "bracket", mesh.vertices, mesh.faces, T_world_part, OBJECT_RGB, "object")
        panel = Panel("", (part,), view, part.world_vertices())
        camera = fit_camera(panel.focus, view, 320, 240)
        pictures.append(shade_and_rasterize(panel, camera, RenderParams()))
    same = pictures[0].triangle == pictures[1].triangle
    assert same.mean() > 0.995
    assert np.allclose(pictures[0].rgb, pictures[1].rgb, atol=1e-4) or (np.abs(pictures[0].rgb - pictures[1].rgb)
                                                                        .max(axis=2) > 1e-3).mean() < 0.005


# ---- the three forms -----------------------------------------------------------------------

def test_database_picture_shows_every_cluster_of_a_box_and_its_grasps(dualarm, tmp_path, bar_db):
    db_path, db = bar_db
    result = dualarm("show", db_path, "--out", tmp_path / "c.png", "--glb", tmp_path / "c.glb",
                     "--width", SIZE[0], "--height", SIZE[1])
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["panels"] == 2
    assert_picture(tmp_path / "c.png")
    colours = cluster_colours(db.clusters.contacting)
    assert db.clusters.count == 6 and db.clusters.contacting.all()
    for rgb in colours:   # two opposite views see all six faces
        assert colour_pixels(tmp_path / "c.png", rgb) > 200, rgb
    glb = trimesh.load(tmp_path / "c.glb")
    assert len(glb.geometry) == 6 and len(glb.graph.nodes_geometry) == 6
    assert np.allclose(glb.bounds, [db.mesh.vertices.min(axis=0), db.mesh.vertices.max(axis=0)])

    assert db.grasps["right"].count > 0
    result = dualarm("show", db_path, "--out", tmp_path / "g.png", "--grasps", "right", "--width", SIZE[0],
                     "--height", SIZE[1])
    assert result.returncode == 0, result.stderr
    assert colour_pixels(tmp_path / "g.png", GRASP_RGB["right"], 0.05) > 50
    assert colour_pixels(tmp_path / "g.png", GRASP_RGB["left"], 0.05) == 0
    assert colour_pixels(tmp_path / "c.png", GRASP_RGB["right"], 0.05) == 0


def box_rest_placements(path: Path, mesh_file: Path) -> list[np.ndarray]:
    """Rests of a box on the plane z = 0 (each face down in turn), as plan-place JSON Lines."""
    vertices = trimesh.load(mesh_file).vertices
    poses = []
    with open(path, "w") as fh:
        for i, rotvec in enumerate(([0, 0, 0], [np.pi / 2, 0, 0], [0, np.pi / 2, 0])):
            T = np.eye(4)
            T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
            low = vertices @ T[:3, :3].T
            T[:3, 3] = [0.02 * i, 0.0, -low[:, 2].min()]
            bottom = low[low[:, 2] < low[:, 2].min() + 1e-9] + T[:3, 3]
            fh.write(json.dumps({"pose": pose_to_json(T), "distance": 0.01 * i, "stability_margin": 0.01,
                                 "contact_points": bottom.tolist()}) + "\n")
            poses.append(T)
    return poses


def test_placement_picture_shows_the_object_on_the_environment(dualarm, tmp_path, bar_db):
    write_environment_db(tmp_path / "table.h5", OBJECTS / "fixtures" / "table.stl")
    poses = box_rest_placements(tmp_path / "place.jsonl", OBJECTS / "bar.stl")
    args = ("show", "--placements", tmp_path / "place.jsonl", "--object-db", bar_db[0],
            "--env-db", tmp_path / "table.h5", "--width", SIZE[0], "--height", SIZE[1])
    result = dualarm(*args, "--out", tmp_path / "p.png", "--glb", tmp_path / "p.glb", "--top", 2)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["panels"] == 2
    assert_picture(tmp_path / "p.png")
    assert colour_pixels(tmp_path / "p.png", OBJECT_RGB) > 200
    assert colour_pixels(tmp_path / "p.png", FIXTURE_RGB) > 10000
    glb = trimesh.load(tmp_path / "p.glb")
    assert len(glb.geometry) == 2 and len(glb.graph.nodes_geometry) == 4   # environment and object, in 2 panels
    object_nodes = [n for n in glb.graph.nodes_geometry if glb.graph[n][1] == "object"]
    first = min(object_nodes, key=lambda n: n.startswith("panel 2"))
    assert np.allclose(glb.graph[first][0], poses[0])
    assert_input_error(dualarm(*args[:3], "--out", tmp_path / "x.png"), "needs both --object-db")
    assert_input_error(dualarm(*args, "--out", tmp_path / "x.png", "--grasps", "left"), "--grasps")
    assert_input_error(dualarm("show", tmp_path / "table.h5", "--out", tmp_path / "x.png", "--grasps", "left"),
                       "environment database holds no grasps")


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    return hand_built_plan(tmp_path_factory.mktemp("plan") / "plan.json")


def test_plan_picture_and_glb_show_robot_fixtures_and_object_in_every_step(dualarm, tmp_path, plan_file):
    result = dualarm("show", plan_file, "--out", tmp_path / "plan.png", "--glb", tmp_path / "plan.glb",
                     "--width", SIZE[0], "--height", SIZE[1])
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["panels"] == len(STEPS)
    png = tmp_path / "plan.png"
    assert_picture(png)
    assert colour_pixels(png, OBJECT_RGB) > 3 * 20
    assert colour_pixels(png, ROBOT_RGB) > 3 * 5000
    assert colour_pixels(png, FIXTURE_RGB) > 3 * 5000
    plan = json.loads(plan_file.read_text())
    robot = RobotMeshes(Path(plan["robot"]["urdf"]), tuple(map(Path, plan["robot"]["package_dirs"])), "collision")
    per_step = len(robot.meshes) + len(plan["scene"]["fixtures"]) + 1
    glb = trimesh.load(tmp_path / "plan.glb")
    assert len(glb.geometry) == per_step                          # each mesh stored once
    assert len(glb.graph.nodes_geometry) == len(STEPS) * per_step  # and placed in every step
    # step 1 is not shifted: its object sits at the plan's object pose
    node = next(n for n in glb.graph.nodes_geometry if n.startswith("panel 1:") and n.endswith("/object"))
    T_world_object = trimesh.transformations.quaternion_matrix(np.roll(plan["steps"][0]["object_pose"]["quat_xyzw"], 1))
    T_world_object[:3, 3] = plan["steps"][0]["object_pose"]["xyz"]
    assert np.allclose(glb.graph[node][0], T_world_object, atol=1e-9)


def test_plan_with_visual_meshes_uses_the_urdf_colours(dualarm, tmp_path, plan_file):
    result = dualarm("show", plan_file, "--out", tmp_path / "v.png", "--robot-geometry", "visual",
                     "--width", SIZE[0], "--height", SIZE[1])
    assert result.returncode == 0, result.stderr
    png = tmp_path / "v.png"
    assert_picture(png)
    assert colour_pixels(png, (0.5, 0.1, 0.1)) > 3 * 2000   # Baxter's red arms (URDF material)
    assert colour_pixels(png, OBJECT_RGB) > 3 * 20
    assert colour_pixels(png, ROBOT_RGB) == 0


def test_bad_plans_and_bad_combinations_are_input_errors(dualarm, tmp_path, plan_file):
    out = ("--out", tmp_path / "x.png")
    assert_input_error(dualarm("show", *out), "give one of a database")
    assert_input_error(dualarm("show", plan_file), "--out")
    assert_input_error(dualarm("show", plan_file, *out, "--width", 10), "--width")
    assert_input_error(dualarm("show", plan_file, *out, "--top", 3, "--placements", plan_file), "not two of them")
    assert_input_error(dualarm("show", plan_file, *out, "--env-db", plan_file), "--env-db applies to the placements")
    plan = json.loads(plan_file.read_text())
    del plan["steps"][1]["q"]["left_e0"]
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps(plan))
    assert_input_error(dualarm("show", broken, *out), "step 2", "missing: left_e0")
    broken.write_text(json.dumps({"status": "no_plan", "reason": "nothing reachable"}))
    assert_input_error(dualarm("show", broken, *out), "no_plan")
    broken.write_text("{not json")
    assert_input_error(dualarm("show", broken, *out), "malformed JSON")
    assert not (tmp_path / "x.png").exists()


def test_configuration_names_unknown_joints(plan_file):
    plan = json.loads(plan_file.read_text())
    robot = RobotMeshes(Path(plan["robot"]["urdf"]), tuple(map(Path, plan["robot"]["package_dirs"])), "collision")
    q = dict(plan["steps"][0]["q"], elbow_of_a_third_arm=0.0)
    with pytest.raises(InputError, match="unknown: elbow_of_a_third_arm"):
        robot.configuration(q, "plan")

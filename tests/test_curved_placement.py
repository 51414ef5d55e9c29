"""plan-place on curved parts made here (an ellipsoid, a noisy sphere, a rounded box, a lying cylinder).

Two judges written without the planner's code: a settle check (the lowest points within 0.1 mm
of the table surround the centre of mass, so the part does not roll or tip) and trimesh's
``compute_stable_poses`` (every rest it finds with probability over 1% is among the answers).
"""

from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import Delaunay

from dualarm_cli.builder import BuildParams, build_environment_database, build_object_database
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.params import GraspParams, PlaceParams, RegraspParams
from dualarm_cli.placement.planner import plan_place
from conftest import OBJECTS

SETTLE = 1e-4                     # m: the points that carry the part lie this close to the table
SMALL = BuildParams(grasp=GraspParams(max_grasps=20), regrasp=RegraspParams(handover_grid=(1, 1, 1), orientation_spins=1))


def curved_meshes() -> dict:
    """The curved test parts (metres), reproducible."""
    rng = np.random.default_rng(7)
    ellipsoid = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    ellipsoid.apply_scale([0.03, 0.02, 0.014])
    noisy = trimesh.creation.icosphere(subdivisions=1, radius=0.02)
    noisy.vertices *= (1.0 + rng.uniform(-0.04, 0.04, len(noisy.vertices)))[:, None]
    corners = [trimesh.creation.icosphere(subdivisions=1, radius=0.006).apply_translation([sx * 0.02, sy * 0.014, sz * 0.01])
               for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    rounded = trimesh.util.concatenate(corners).convex_hull
    cylinder = trimesh.creation.cylinder(radius=0.015, height=0.06, sections=20)
    return {"ellipsoid": ellipsoid, "noisy_sphere": noisy, "rounded_box": rounded, "cylinder": cylinder}


@lru_cache(maxsize=None)
def curved_db(name: str, tmp: str):
    path = Path(tmp) / f"{name}.stl"
    curved_meshes()[name].export(path)
    return build_object_database(load_mesh(path), load_robot_spec("baxter"), params=SMALL)


@lru_cache(maxsize=None)
def table_db():
    return build_environment_database(load_mesh(OBJECTS / "fixtures" / "table.stl", max_extent=10.0))


def settles(T_world_object, vertices, com, top):
    """Does the part rest where it is: no vertex below the table, the lowest within SETTLE of it,
    and the centre of mass above the hull of the vertices within SETTLE of the table?"""
    v = vertices @ T_world_object[:3, :3].T + T_world_object[:3, 3]
    c = T_world_object[:3, :3] @ com + T_world_object[:3, 3]
    if v[:, 2].min() < top - 1e-6 or v[:, 2].min() > top + SETTLE:
        return False
    low = v[v[:, 2] <= top + SETTLE, :2]
    if len(low) < 3:
        return False
    try:
        return bool(Delaunay(low).find_simplex(c[:2]) >= 0)
    except Exception:          # collinear: no area to stand on
        return False


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    return str(tmp_path_factory.mktemp("curved"))


@pytest.mark.parametrize("name", ["ellipsoid", "noisy_sphere", "rounded_box", "cylinder"])
def test_every_placement_of_a_curved_part_settles_and_covers_trimesh_stable_poses(name, tmp):
    obj, table = curved_db(name, tmp), table_db()
    top = float(table.mesh.vertices[:, 2].max())
    params = replace(PlaceParams(), rotations=1, positions=1, merge_symmetric=False)
    result = plan_place(obj, table, np.eye(4), np.array([0.0, 0.0, top]), top=500, radius=0.05, params=params)
    assert result.placements
    for p in result.placements:
        assert settles(p.T_world_object, obj.mesh.vertices, obj.mesh.com, top), p
    mesh = trimesh.Trimesh(obj.mesh.vertices, obj.mesh.faces, process=False)
    transforms, probability = trimesh.poses.compute_stable_poses(mesh, center_mass=obj.mesh.com)
    found = np.array([p.T_world_object[:3, :3].T @ [0.0, 0.0, -1.0] for p in result.placements])
    for T in transforms[probability > 0.01]:
        down = T[:3, :3].T @ [0.0, 0.0, -1.0]                  # the object-frame direction that faces the table
        assert np.max(found @ down) > np.cos(0.02), (name, down)


def test_a_curved_part_is_placed_on_its_flattest_side_without_judging_its_sides(tmp):
    """Of a scanned-like ellipsoid's hundreds of hull facets, equally near the point, the planner judges those
    the part stands on first: the first placement is the lowest (the shortest semi-axis up, centre of mass
    14 mm above the table), found after judging fewer than 5% of the facets (nearest first alone, in facet
    order, judged 272 of the 414 unstable before it)."""
    obj, table = curved_db("ellipsoid", tmp), table_db()
    top = float(table.mesh.vertices[:, 2].max())
    result = plan_place(obj, table, np.eye(4), np.array([0.0, 0.0, top]), top=1, radius=0.05)
    (placement,) = result.placements
    assert settles(placement.T_world_object, obj.mesh.vertices, obj.mesh.com, top)
    com_z = placement.T_world_object[:3, :3] @ obj.mesh.com + placement.T_world_object[:3, 3]
    assert abs(com_z[2] - top - 0.014) < 5e-4, com_z[2] - top
    assert result.counts.unstable < 0.05 * result.counts.pairs, result.counts

"""Planar clustering: geometric truths on boxes, tessellated cylinders, the parts and fixtures."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial.transform import Rotation

from dualarm_cli.errors import InputError
from dualarm_cli.geometry.clusters import cluster_mesh
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.params import ClusterParams
from conftest import OBJECTS, ROOT

PARTS = sorted((OBJECTS).glob("*.stl"))
FIXTURES = sorted((OBJECTS / "fixtures").glob("*.stl"))
PARAMS = ClusterParams()


def load(path: Path) -> trimesh.Trimesh:
    mesh = load_mesh(path, max_extent=10.0)
    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)


def _bench_module():
    spec = importlib.util.spec_from_file_location("bench_clustering", ROOT / "bench" / "clustering.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def perturbed_cylinder(sections: int = 100, subdivisions: int = 2, seed: int = 0) -> trimesh.Trimesh:
    """The bench's perturbed cylinder (1 um noise), smaller."""
    vertices, faces = _bench_module().perturbed_cylinder(sections, subdivisions, seed=seed)
    return trimesh.Trimesh(vertices, faces, process=False)


def assert_invariants(mesh: trimesh.Trimesh, c, params: ClusterParams = PARAMS) -> None:
    """What every clustering must satisfy, whatever the mesh."""
    faces, vertices = np.asarray(mesh.faces), np.asarray(mesh.vertices)
    assert c.face_cluster.shape == (len(faces),)
    assert set(np.unique(c.face_cluster)) == set(range(c.count))
    assert np.allclose(np.linalg.norm(c.normal, axis=1), 1.0)
    assert np.isclose(c.area.sum(), mesh.area, rtol=1e-12)
    assert np.allclose(np.einsum("ij,ij->i", c.normal, c.centroid), c.offset)
    # every face lies on its cluster's plane within the distance bound, its normal within the angle
    n = c.normal[c.face_cluster]
    height = np.einsum("fkj,fj->fk", vertices[faces], n) - c.offset[c.face_cluster][:, None]
    assert np.abs(height).max() <= params.plane_distance + 1e-12
    assert np.all(np.einsum("ij,ij->i", mesh.face_normals, n) >= np.cos(params.normal_angle) - 1e-12)
    # every cluster is one edge-connected piece
    inner = mesh.face_adjacency[c.face_cluster[mesh.face_adjacency[:, 0]] == c.face_cluster[mesh.face_adjacency[:, 1]]]
    graph = coo_matrix((np.ones(len(inner)), (inner[:, 0], inner[:, 1])), shape=(len(faces), len(faces)))
    assert connected_components(graph, directed=False)[0] == c.count
    # boundary loops lie on their plane and enclose the cluster's projected area (Stokes)
    start, loop_cluster = c.boundary_loop_start, c.boundary_loop_cluster
    assert start[0] == 0 and start[-1] == len(c.boundary_points) and np.all(np.diff(start) >= 3)
    loop_normal = c.normal[np.repeat(loop_cluster, np.diff(start))]
    assert np.allclose(np.einsum("ij,ij->i", loop_normal, c.boundary_points),
                       c.offset[np.repeat(loop_cluster, np.diff(start))])
    projected = np.bincount(c.face_cluster, weights=mesh.area_faces * np.einsum(
        "ij,ij->i", mesh.face_normals, n), minlength=c.count)
    enclosed = np.zeros(c.count)
    for cluster in range(c.count):
        loops = c.boundary_loops(cluster)
        areas = [0.5 * np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0) @ c.normal[cluster] for p in loops]
        assert areas and areas[0] > 0, "the first loop of a cluster is its outer, counter-clockwise one"
        enclosed[cluster] = sum(areas)
    assert np.allclose(enclosed, projected, rtol=1e-9, atol=1e-12)


def assert_no_merge_fits(mesh: trimesh.Trimesh, c, params: ClusterParams = PARAMS) -> None:
    """No two neighbouring clusters with normals within the angle bound fit one plane together."""
    adjacency = mesh.face_adjacency
    a, b = c.face_cluster[adjacency[:, 0]], c.face_cluster[adjacency[:, 1]]
    pairs = np.unique(np.sort(np.stack([a, b], axis=1)[a != b], axis=1), axis=0)
    for i, j in pairs:
        if c.normal[i] @ c.normal[j] < np.cos(params.normal_angle):
            continue
        union = np.flatnonzero((c.face_cluster == i) | (c.face_cluster == j))
        area = mesh.area_faces[union]
        n = (mesh.face_normals[union] * area[:, None]).sum(axis=0)
        n /= np.linalg.norm(n)
        centre = (mesh.triangles_center[union] * area[:, None]).sum(axis=0) / area.sum()
        distance = np.abs((mesh.triangles[union] - centre) @ n).max()
        angle_ok = np.all(mesh.face_normals[union] @ n >= np.cos(params.normal_angle))
        assert distance > params.plane_distance or not angle_ok, (i, j)


def hull_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """How deep ``points (N, 3)`` lie inside the convex hull (m, 0 on its surface)."""
    hull = mesh.convex_hull
    return -(points @ hull.face_normals.T - np.einsum("ij,ij->i", hull.face_normals,
                                                       hull.triangles[:, 0])).max(axis=1)


def inside_clusters(mesh: trimesh.Trimesh, c, depth: float = 1e-3) -> set[int]:
    """Clusters whose faces all lie deeper than ``depth`` inside the convex hull."""
    deep = hull_distance(mesh, mesh.triangles_center) > depth
    return {k for k in range(c.count) if deep[c.face_cluster == k].all()}


def test_cube_gives_six_convex_contacting_axis_clusters():
    mesh = trimesh.creation.box((0.10, 0.06, 0.04))
    c = cluster_mesh(mesh.vertices, mesh.faces, "object")
    assert c.count == 6
    axes = np.vstack([np.eye(3), -np.eye(3)])
    assert np.allclose(np.sort(c.normal @ axes.T, axis=0)[-1], 1.0)    # each axis direction once
    assert np.allclose(np.sort(c.offset), [0.02, 0.02, 0.03, 0.03, 0.05, 0.05])
    assert np.all(c.convexity == 1) and np.all(c.contacting)
    assert_invariants(mesh, c)
    for cluster in range(6):
        (loop,) = c.boundary_loops(cluster)
        assert len(loop) == 4


def test_cube_as_environment_supports_on_top_not_underneath():
    mesh = trimesh.creation.box((0.4, 0.4, 0.1))
    c = cluster_mesh(mesh.vertices, mesh.faces, "environment")
    top, bottom = np.argmax(c.normal[:, 2]), np.argmin(c.normal[:, 2])
    assert c.contacting[top] and not c.contacting[bottom]
    assert c.contacting.sum() == 5                                      # top and four walls


@pytest.mark.parametrize("sections", [32, 64, 128])
def test_cylinder_caps_are_single_clusters_and_side_is_several(sections):
    mesh = trimesh.creation.cylinder(radius=0.02, height=0.05, sections=sections)
    c = cluster_mesh(mesh.vertices, mesh.faces, "object")
    assert_invariants(mesh, c)
    assert_no_merge_fits(mesh, c)
    face_z = mesh.face_normals[:, 2]
    for sign in (1.0, -1.0):
        cap = np.isclose(face_z, sign)
        (cap_cluster,) = np.unique(c.face_cluster[cap])
        assert np.array_equal(c.face_cluster == cap_cluster, cap)
        assert len(c.boundary_loops(cap_cluster)) == 1
    side = np.unique(c.face_cluster[np.abs(face_z) < 0.5])
    assert len(side) >= 360 / (2 * np.degrees(PARAMS.normal_angle)) - 1
    assert np.all(np.abs(c.normal[side, 2]) < 1e-9)
    assert np.all(c.convexity == 1) and np.all(c.contacting)


@pytest.mark.parametrize("sections", [64, 400])
def test_distance_bound_alone_splits_a_cylinder_side(sections):
    params = ClusterParams(normal_angle=1.2)                           # the angle test lets 69 deg through
    mesh = trimesh.creation.cylinder(radius=0.02, height=0.05, sections=sections)
    c = cluster_mesh(mesh.vertices, mesh.faces, "object", params)
    assert_invariants(mesh, c, params)
    side = np.unique(c.face_cluster[np.abs(mesh.face_normals[:, 2]) < 0.5])
    # a chord of the 2 cm radius deviating at most 0.5 mm from its plane spans < 2 acos(1 - 2 * 0.5 / 20)
    assert len(side) >= 2 * np.pi / (2 * np.arccos(1 - 2 * params.plane_distance / 0.02))


@pytest.mark.parametrize("sections, subdivisions", [(0, 0), (400, 1), (1600, 0), (800, 2)],
                         ids=["icosphere", "cylinder 400x4", "cylinder 1600", "cylinder 800x16"])
def test_curved_convex_surfaces_are_convex_and_their_inside_concave(sections, subdivisions):
    """(800, 2) leaves small clusters enclosed by one strip: the centroid rule must decide them."""
    if sections == 0:
        mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    else:
        mesh = perturbed_cylinder(sections, subdivisions)
    outside = cluster_mesh(mesh.vertices, mesh.faces, "object")
    assert np.all(outside.convexity == 1)
    inside = cluster_mesh(mesh.vertices, mesh.faces[:, ::-1], "environment")     # the cavity it leaves
    assert np.all(inside.convexity == -1)


@pytest.mark.parametrize("sections, subdivisions", [(100, 2), (1600, 0)])
def test_perturbed_cylinder_keeps_its_caps_whole(sections, subdivisions):
    mesh = perturbed_cylinder(sections, subdivisions)
    c = cluster_mesh(mesh.vertices, mesh.faces, "object")
    assert_invariants(mesh, c)
    assert_no_merge_fits(mesh, c)
    for sign in (1.0, -1.0):
        cap = mesh.face_normals[:, 2] * sign > 0.99
        assert len(np.unique(c.face_cluster[cap])) == 1


def test_a_zero_area_face_joins_the_plane_it_lies_in():
    box = trimesh.creation.box((0.1, 0.06, 0.04))
    vertices, faces = np.asarray(box.vertices), np.asarray(box.faces)
    tri = faces[0]
    longest = np.argmax(np.linalg.norm(vertices[tri] - vertices[np.roll(tri, -1)], axis=1))
    a, b, c = np.roll(tri, -longest - 1)                    # c-a: the diagonal of the box face's quad
    vertices = np.vstack([vertices, 0.5 * (vertices[c] + vertices[a])])
    m = len(vertices) - 1
    faces = np.vstack([faces[1:], [[a, b, m], [m, b, c], [a, m, c]]])   # a-m-c: zero area, watertight
    assert trimesh.Trimesh(vertices, faces, process=False).is_watertight
    clusters = cluster_mesh(vertices, faces, "object")
    assert clusters.count == 6
    split = clusters.face_cluster[-3:]
    assert np.all(split == split[0])
    assert np.array_equal(clusters.face_cluster == split[0], np.isclose(
        np.abs((vertices[faces].mean(axis=1) - vertices[a]) @ clusters.normal[split[0]]), 0.0))
    assert np.isclose(clusters.area.sum(), box.area)
    assert sorted(np.bincount(clusters.face_cluster)) == [2, 2, 2, 2, 2, 4]


def test_open_sheet_is_one_flat_supporting_cluster():
    sheet = trimesh.creation.box((0.3, 0.2, 0.01))
    top = sheet.face_normals[:, 2] > 0.5
    vertices, faces = sheet.vertices, sheet.faces[top]
    for _ in range(3):
        vertices, faces = trimesh.remesh.subdivide(vertices, faces)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    c = cluster_mesh(mesh.vertices, mesh.faces, "environment")
    assert c.count == 1 and c.convexity[0] == 0 and c.contacting[0]
    assert_invariants(mesh, c)
    assert len(c.boundary_loops(0)) == 1


@pytest.mark.parametrize("path", PARTS + FIXTURES, ids=lambda p: p.name)
def test_invariants_on_parts_and_fixtures(path):
    mesh = load(path)
    kind = "environment" if path.parent.name == "fixtures" else "object"
    assert_invariants(mesh, cluster_mesh(mesh.vertices, mesh.faces, kind))


@pytest.mark.parametrize("path", PARTS + FIXTURES, ids=lambda p: p.name)
def test_faceted_parts_cluster_into_trimesh_facets(path):
    """Their facets meet at 11 degrees or more, so each cluster is one coplanar facet."""
    mesh = load(path)
    c = cluster_mesh(mesh.vertices, mesh.faces, "object")
    facet_of_face = np.arange(len(mesh.faces))              # a face in no facet is its own group
    for k, facet in enumerate(mesh.facets):
        facet_of_face[facet] = len(mesh.faces) + k
    pairs = np.unique(np.stack([c.face_cluster, facet_of_face], axis=1), axis=0)
    assert len(pairs) == c.count == len(np.unique(facet_of_face))


@pytest.mark.parametrize("name, expected_inside", [("l_bracket", 2), ("notched_block", 3), ("t_part", 4)])
def test_faces_inside_the_hull_are_concave_and_not_contacting(name, expected_inside):
    mesh = load(OBJECTS / f"{name}.stl")
    c = cluster_mesh(mesh.vertices, mesh.faces, "object")
    inside = inside_clusters(mesh, c)
    assert len(inside) == expected_inside
    for cluster in range(c.count):
        if cluster in inside:
            assert c.convexity[cluster] == -1 and not c.contacting[cluster]
        else:
            assert c.convexity[cluster] == 1 and c.contacting[cluster]


def test_l_bracket_inner_corner_faces_are_concave():
    mesh = load(OBJECTS / "l_bracket.stl")
    c = cluster_mesh(mesh.vertices, mesh.faces, "object")
    inner = sorted(inside_clusters(mesh, c))
    assert len(inner) == 2
    assert abs(c.normal[inner[0]] @ c.normal[inner[1]]) < 1e-9        # the two faces of the corner
    shared = set(mesh.faces[c.face_cluster == inner[0]].ravel()) & set(mesh.faces[c.face_cluster == inner[1]].ravel())
    assert len(shared) >= 2                                            # they meet along the corner edge
    assert np.all(c.convexity[inner] == -1)


def test_tray_floor_and_inner_walls_are_contacting_underside_is_not():
    mesh = load(OBJECTS / "fixtures" / "tray.stl")
    c = cluster_mesh(mesh.vertices, mesh.faces, "environment")
    cavity = inside_clusters(mesh, c)
    floor = [k for k in cavity if c.normal[k, 2] > 0.99]
    walls = [k for k in cavity if abs(c.normal[k, 2]) < 0.01]
    assert len(floor) == 1 and len(walls) == 4 and len(cavity) == 5
    assert np.all(c.contacting[list(cavity)]) and np.all(c.convexity[list(cavity)] == -1)
    underside = np.flatnonzero(c.normal[:, 2] < -0.99)
    assert len(underside) == 1 and not c.contacting[underside[0]]
    rim = np.flatnonzero((c.normal[:, 2] > 0.99) & (c.offset > 0.049))
    assert len(rim) == 1 and len(c.boundary_loops(rim[0])) == 2          # outer loop and the cavity's hole


def test_v_groove_faces_are_concave_contacting_sides():
    mesh = load(OBJECTS / "fixtures" / "v_groove.stl")
    c = cluster_mesh(mesh.vertices, mesh.faces, "environment")
    groove = np.flatnonzero(np.isclose(c.normal[:, 2], np.sqrt(0.5)))
    assert len(groove) == 2
    assert np.all(c.convexity[groove] == -1) and np.all(c.contacting[groove])
    assert np.isclose(c.normal[groove[0]] @ c.normal[groove[1]], 0.0, atol=1e-6)   # float32 STL


def _matching_loop(loop: np.ndarray, candidates: list[np.ndarray]) -> bool:
    for other in candidates:
        if len(other) != len(loop):
            continue
        first = np.flatnonzero(np.linalg.norm(other - loop[0], axis=1) < 1e-9)
        if any(np.allclose(np.roll(other, -k, axis=0), loop, atol=1e-9) for k in first):
            return True
    return False


@pytest.mark.parametrize("name", ["l_bracket", "peg", "notched_block", "perturbed_cylinder"])
def test_rotating_the_mesh_rotates_the_clusters(name):
    mesh = perturbed_cylinder(sections=40, subdivisions=1) if name == "perturbed_cylinder" else \
        load(OBJECTS / f"{name}.stl")
    rng = np.random.default_rng(7)
    R = Rotation.random(random_state=rng).as_matrix()
    t = rng.uniform(-0.1, 0.1, 3)
    moved = mesh.vertices @ R.T + t
    a = cluster_mesh(mesh.vertices, mesh.faces, "object")
    b = cluster_mesh(moved, mesh.faces, "object")
    assert a.count == b.count
    pairs = np.unique(np.stack([a.face_cluster, b.face_cluster], axis=1), axis=0)
    assert len(pairs) == a.count                                       # the same face partition
    to_b = np.empty(a.count, dtype=np.int64)
    to_b[pairs[:, 0]] = pairs[:, 1]
    assert np.allclose(b.normal[to_b], a.normal @ R.T, atol=1e-9)
    assert np.allclose(b.centroid[to_b], a.centroid @ R.T + t, atol=1e-9)
    assert np.allclose(b.offset[to_b], a.offset + b.normal[to_b] @ t, atol=1e-9)
    assert np.allclose(b.area[to_b], a.area, rtol=1e-9)
    assert np.array_equal(b.convexity[to_b], a.convexity)
    assert np.array_equal(b.contacting[to_b], a.contacting)
    for cluster in range(a.count):
        loops_a = [p @ R.T + t for p in a.boundary_loops(cluster)]
        loops_b = b.boundary_loops(int(to_b[cluster]))
        assert len(loops_a) == len(loops_b)
        assert all(_matching_loop(loop, loops_b) for loop in loops_a)


def test_tighter_distance_bound_splits_the_curved_side_further():
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.05, sections=256)
    loose = cluster_mesh(mesh.vertices, mesh.faces, "object")
    tight_params = ClusterParams(plane_distance=5e-5)
    tight = cluster_mesh(mesh.vertices, mesh.faces, "object", tight_params)
    assert tight.count > loose.count
    assert_invariants(mesh, tight, tight_params)


@pytest.mark.parametrize("vertices, faces, kind", [
    (np.zeros((3, 2)), np.array([[0, 1, 2]]), "object"),
    (np.eye(3), np.array([[0, 1, 3]]), "object"),
    (np.eye(3), np.array([[0.0, 1.0, 2.0]]), "object"),
    (np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]]), np.array([[0, 1, 2]]), "object"),
    (np.eye(3), np.array([[0, 1, 2]]), "fixture"),
    (np.eye(3), np.zeros((0, 3), dtype=int), "object"),
    (np.zeros((3, 3)), np.array([[0, 1, 2]]), "object"),
])
def test_bad_input_raises_input_error(vertices, faces, kind):
    with pytest.raises(InputError):
        cluster_mesh(vertices, faces, kind)


@pytest.mark.parametrize("change", [{"plane_distance": 0.0}, {"normal_angle": -0.1}, {"grow_margin": 1.5}])
def test_bad_parameters_raise_input_error(change):
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    with pytest.raises(InputError, match=next(iter(change))):
        cluster_mesh(box.vertices, box.faces, "object", ClusterParams(**change))

"""The placement planner on the shipped parts and fixtures: physical invariants of every answer."""

from dataclasses import replace
from functools import lru_cache

import fcl
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from dualarm_cli.builder import BuildParams, build_environment_database, build_object_database
from dualarm_cli.errors import NoSolution
from dualarm_cli.geometry.support import static_equilibrium, support_margin
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.params import ContactParams, GraspParams, PlaceParams, RegraspParams
from dualarm_cli.placement.planner import plan_place
from dualarm_cli.poses import rotation_angle
from conftest import OBJECTS

PARTS = sorted(p.stem for p in (OBJECTS).glob("*.stl"))
TOL = 1e-3
UP = np.array([0.0, 0.0, 1.0])


# placement needs the mesh and clusters only: a small regrasp set keeps the builds fast
SMALL = BuildParams(grasp=GraspParams(max_grasps=60), regrasp=RegraspParams(handover_grid=(1, 1, 1), orientation_spins=1))


@lru_cache(maxsize=None)
def object_db(name):
    return build_object_database(load_mesh(OBJECTS / f"{name}.stl"), load_robot_spec("baxter"), params=SMALL)


@lru_cache(maxsize=None)
def env_db(name, path=None):
    mesh = load_mesh(path or OBJECTS / "fixtures" / f"{name}.stl", max_extent=10.0)
    return build_environment_database(mesh)


def bvh(vertices, faces):
    """A python-fcl BVH (the independent collision library of the tests and the checker)."""
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int32))
    model.endModel()
    return fcl.CollisionObject(model, fcl.Transform())


def world_vertices(db, T):
    return db.mesh.vertices @ T[:3, :3].T + T[:3, 3]


def surface_distance(triangles, points):
    """Distance (m) from each of ``points`` (P, 3) to the nearest of ``triangles`` (F, 3, 3)."""
    return np.array([np.min(np.linalg.norm(trimesh.triangles.closest_point(triangles, np.tile(p, (len(triangles), 1)))
                                           - p, axis=1)) for p in points])


def inside_depth(points, triangles):
    """How deep (m) the deepest of ``points`` (P, 3) lies inside the closed mesh ``triangles`` (F, 3, 3): its
    distance to the surface if its winding number (Van Oosterom and Strackee's solid angles) says inside, else 0."""
    if len(points) == 0:
        return 0.0
    a, b, c = (triangles[None, :, k] - points[:, None] for k in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
    det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc + np.einsum("pfi,pfi->pf", b, c) * la \
        + np.einsum("pfi,pfi->pf", c, a) * lb
    winding = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)
    inside = points[winding > 0.5]
    return float(np.max(surface_distance(triangles, inside), initial=0.0))


def env_contact_normals(env, T_world_env, point):
    """Normals (world) of every environment face that ``point`` lies on (within TOL, inside the triangle)."""
    triangles = world_vertices(env, T_world_env)[env.mesh.faces]
    normals = trimesh.triangles.normals(triangles)[0]
    closest = trimesh.triangles.closest_point(triangles, np.tile(point, (len(triangles), 1)))
    on = np.linalg.norm(closest - point, axis=1) <= TOL
    unique = []
    for n in normals[on]:
        if not any(n @ u > 0.999 for u in unique):
            unique.append(n)
    return unique


def assert_valid(placement, obj, env, T_world_env=np.eye(4), mu=0.5):
    """The invariants every returned placement must satisfy, checked independently of the planner."""
    T = placement.T_world_object
    env_fcl, obj_fcl = bvh(world_vertices(env, T_world_env), env.mesh.faces), bvh(obj.mesh.vertices, obj.mesh.faces)
    obj_fcl.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))
    # No vertex of either body lies deeper than TOL inside the other (winding numbers; FCL's
    # mesh-mesh penetration depth means nothing for touching faces).
    env_triangles = world_vertices(env, T_world_env)[env.mesh.faces]
    obj_triangles = world_vertices(obj, T)[obj.mesh.faces]
    lo, hi = obj_triangles.reshape(-1, 3).min(axis=0) - TOL, obj_triangles.reshape(-1, 3).max(axis=0) + TOL
    env_points = world_vertices(env, T_world_env)
    near = env_points[np.all((env_points >= lo) & (env_points <= hi), axis=1)]
    depth = max(inside_depth(world_vertices(obj, T), env_triangles), inside_depth(near, obj_triangles))
    assert depth <= TOL, f"penetrates {depth * 1000:.2f} mm"
    distance = fcl.DistanceResult()
    gap = fcl.distance(env_fcl, obj_fcl, fcl.DistanceRequest(), distance)
    assert gap <= TOL, f"floats {gap * 1000:.2f} mm above the environment"
    # Every contact point is on both surfaces.
    points = placement.contact_points
    assert len(points) >= 3
    for triangles in (world_vertices(obj, T)[obj.mesh.faces], world_vertices(env, T_world_env)[env.mesh.faces]):
        assert np.max(surface_distance(triangles, points)) <= TOL
    # Equilibrium with the environment's own face normals at the contacts.
    com = T[:3, :3] @ obj.mesh.com + T[:3, 3]
    pts, nrm = [], []
    for p in points:
        for n in env_contact_normals(env, T_world_env, p):
            pts.append(p)
            nrm.append(n)
    assert static_equilibrium(np.array(pts), np.array(nrm), com, obj.mesh.mass, mu).feasible
    # The reported margin is the support-polygon margin of the contact points seen from above.
    assert placement.stability_margin == pytest.approx(support_margin(points, com).margin, abs=1e-6)
    if np.all(np.array(nrm) @ UP > 0.9999):  # flat support: the centre of mass is inside the polygon
        assert placement.stability_margin >= -1e-9


def support_normals(transforms):
    """Unit normals (object frame) of the face each ``T_plane_object`` (N, 4, 4) rests on."""
    return [T[:3, :3].T @ -UP for T in transforms]


def same_directions(a, b, angle=0.02):
    return all(any(x @ y > np.cos(angle) for y in b) for x in a) and all(any(x @ y > np.cos(angle) for y in a) for x in b)


@pytest.mark.parametrize("part", PARTS)
def test_rest_orientations_on_a_table_match_trimesh(part):
    obj, table = object_db(part), env_db("table")
    params = replace(PlaceParams(), rotations=1, positions=1, merge_symmetric=False)
    result = plan_place(obj, table, np.eye(4), np.zeros(3), top=10_000, radius=0.05, params=params)
    mesh = trimesh.Trimesh(obj.mesh.vertices, obj.mesh.faces, process=False)
    transforms, probabilities = trimesh.poses.compute_stable_poses(mesh, center_mass=obj.mesh.com)
    expected = support_normals(transforms[probabilities > 0])
    found = support_normals([p.T_world_object for p in result.placements])
    assert same_directions(found, expected), (len(found), len(expected))
    for p in result.placements:
        assert_valid(p, obj, table)


def test_part_in_tray_rests_on_its_floor_inside_the_walls():
    obj, tray = object_db("bar"), env_db("tray")
    result = plan_place(obj, tray, np.eye(4), np.array([0.03, 0.02, 0.01]), top=5)
    for p in result.placements:
        assert_valid(p, obj, tray)
        assert np.allclose(p.contact_points[:, 2], 0.01, atol=TOL)          # on the floor
        v = world_vertices(obj, p.T_world_object)
        assert np.all(np.abs(v[:, 0]) <= 0.1 + TOL) and np.all(np.abs(v[:, 1]) <= 0.075 + TOL)
        assert v[:, 2].min() >= 0.01 - TOL


def groove_face_ids(env):
    normals = env.clusters.normal
    return {int(c) for c in np.flatnonzero(np.abs(np.abs(normals[:, 1]) - np.sqrt(0.5)) < 1e-3)}


def touched_clusters(env, placement, T_world_env=np.eye(4)):
    """Environment clusters whose face some contact point lies on."""
    triangles = world_vertices(env, T_world_env)[env.mesh.faces]
    out = set()
    for p in placement.contact_points:
        d = np.linalg.norm(trimesh.triangles.closest_point(triangles, np.tile(p, (len(triangles), 1))) - p, axis=1)
        out |= {int(env.clusters.face_cluster[f]) for f in np.flatnonzero(d <= TOL)}
    return out


def test_hex_prism_lies_in_the_v_groove_touching_both_faces():
    obj, groove = object_db("hex_prism"), env_db("v_groove")
    result = plan_place(obj, groove, np.eye(4), np.array([0.0, 0.0, 0.02]), top=20)
    # The nearest rests stand the prism on its end against one face and its side (or an edge of
    # it) against the other; further on, it lies along the groove. Every one touches both faces.
    lying = [p for p in result.placements if abs(p.T_world_object[0, 2]) > 0.999]  # axis along the groove
    assert lying
    for p in result.placements:
        assert groove_face_ids(groove) <= touched_clusters(groove, p)
        assert_valid(p, obj, groove)


def test_square_bar_lies_flush_in_the_v_groove_even_without_friction():
    obj, groove = object_db("square_bar"), env_db("v_groove")
    params = replace(PlaceParams(), contact=ContactParams(friction=0.0))
    result = plan_place(obj, groove, np.eye(4), np.array([0.0, 0.0, 0.02]), top=3, params=params)
    best = result.placements[0]
    faces = groove_face_ids(groove)
    triangles = groove.mesh.vertices[groove.mesh.faces]
    for face in faces:                                                       # flush: 4 corners on each face
        on = [p for p in best.contact_points
              if any(np.linalg.norm(trimesh.triangles.closest_point(triangles[groove.clusters.face_cluster == face],
                                                                    np.tile(p, (2, 1))) - p, axis=1) <= TOL)]
        assert len(on) >= 4
    for p in result.placements:
        assert_valid(p, obj, groove, mu=0.0)


def test_thin_part_stands_upright_in_the_slot_held_by_floor_and_walls():
    obj, slot = object_db("bar"), env_db("slot_holder")
    result = plan_place(obj, slot, np.eye(4), np.array([0.0, 0.0, 0.01]), top=5)
    walls_touched = False
    for p in result.placements:
        assert_valid(p, obj, slot)
        assert abs(p.T_world_object[:3, 0] @ UP) > 0.999                     # the 10 cm axis stands upright
        v = world_vertices(obj, p.T_world_object)
        assert v[:, 2].min() == pytest.approx(0.01, abs=TOL)                 # on the pocket's floor
        assert np.all(np.abs(v[:, 0]) <= 0.022 + TOL) and np.all(np.abs(v[:, 1]) <= 0.012 + TOL)
        touched = touched_clusters(slot, p)
        walls_touched |= any(abs(slot.clusters.normal[c] @ UP) < 0.01 for c in touched)
    assert walls_touched


def test_part_rests_against_the_shelf_back_wall_when_the_point_is_near_it():
    obj, shelf = object_db("bar"), env_db("shelf")
    result = plan_place(obj, shelf, np.eye(4), np.array([0.077, 0.0, 0.1]), top=3)
    for p in result.placements:
        assert_valid(p, obj, shelf)
        assert np.any(np.abs(p.contact_points[:, 0] - 0.08) <= TOL)          # on the back wall's face
        assert np.any(np.abs(p.contact_points[:, 2] - 0.1) <= TOL)           # and on the shelf top


def matching(a, b):
    return (np.linalg.norm(a[:3, 3] - b[:3, 3]) < 1e-6) and rotation_angle(a[:3, :3].T @ b[:3, :3]) < 1e-6


@pytest.mark.parametrize("how", ["env_pose", "mesh"])
def test_rotating_environment_and_point_rotates_the_answers(how, tmp_path):
    obj = object_db("bar")
    T_rot = np.eye(4)
    T_rot[:3, :3] = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    T_rot[:3, 3] = [0.3, -0.2, 0.05]
    point = np.array([0.0713, 0.0527, 0.01])                                 # near a tray corner
    params = replace(PlaceParams(), rotations=4, positions=3)
    tray = env_db("tray")
    before = plan_place(obj, tray, np.eye(4), point, top=1000, params=params)
    if how == "env_pose":
        after = plan_place(obj, tray, T_rot, point, top=1000, params=params)
    else:
        mesh = trimesh.load(OBJECTS / "fixtures" / "tray.stl", force="mesh")
        mesh.apply_transform(T_rot)
        mesh.export(tmp_path / "tray_rotated.stl")
        after = plan_place(obj, env_db("tray_rotated", tmp_path / "tray_rotated.stl"), np.eye(4),
                           T_rot[:3, :3] @ point + T_rot[:3, 3], top=1000, params=params)
    assert len(before.placements) == len(after.placements) > 4
    for p in before.placements:
        rotated = T_rot @ p.T_world_object
        twin = [q for q in after.placements if np.linalg.norm(q.T_world_object[:3, 3] - rotated[:3, 3]) < 1e-5
                and rotation_angle(q.T_world_object[:3, :3].T @ rotated[:3, :3]) < 1e-5]
        assert twin and twin[0].distance == pytest.approx(p.distance, abs=1e-6)


def test_far_point_has_no_solution_and_says_why():
    with pytest.raises(NoSolution, match="--radius"):
        plan_place(object_db("bar"), env_db("tray"), np.eye(4), np.array([0.0, 0.0, 0.5]), radius=0.1)


def test_convexity_test_prunes_pairs_before_collision_queries():
    """The slot's pocket floor is concave and small: only faces that fit in it pair with it."""
    slot = plan_place(object_db("bar"), env_db("slot_holder"), np.eye(4), np.array([0.0, 0.0, 0.01]), top=1)
    assert slot.counts.convexity_pruned == 4                 # the bar's four long faces
    assert abs(slot.placements[0].T_world_object[:3, 0] @ UP) > 0.999
    with pytest.raises(NoSolution, match=r"6 cluster pairs \(6 pruned by the Convexity Test\), 0 poses"):
        plan_place(object_db("wide_block"), env_db("slot_holder"), np.eye(4), np.array([0.0, 0.0, 0.01]), radius=0.02)


def test_face_on_a_smaller_rotated_face_touches_over_their_intersection():
    """A 4 cm cube centred on a 3 cm pedestal turned 45 degrees: neither square's corners lie
    inside the other, so the contact is the octagon where their edges cross, and the centre of
    mass is 1.5 cm (the pedestal's half width) inside it."""
    from dualarm_cli.geometry.contact import Fixtures, Surface

    pedestal = trimesh.creation.box(extents=(0.03, 0.03, 0.03))
    pedestal.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 4, [0, 0, 1]))
    cube = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
    T_env_object = np.eye(4)
    T_env_object[2, 3] = 0.015 + 0.02
    contacts = Fixtures([Surface("pedestal", pedestal.vertices, pedestal.faces)], cube.vertices,
                        cube.faces).contact(T_env_object)
    assert len(contacts.points) >= 8
    np.testing.assert_allclose(contacts.points[:, 2], 0.015, atol=1e-9)
    # The octagon's corners: the cube's edges x, y = +-0.02 cross the pedestal's |x| + |y| = 0.015 sqrt 2.
    corner = np.hypot(0.02, 0.015 * np.sqrt(2) - 0.02)
    radius = np.linalg.norm(contacts.points[:, :2], axis=1)
    np.testing.assert_allclose(radius, corner, atol=1e-6)
    assert len(np.unique(np.round(contacts.points, 6), axis=0)) == 8
    margin = support_margin(contacts.points, T_env_object[:3, 3], np.array([0.0, 0.0, -1.0])).margin
    assert margin == pytest.approx(0.015, abs=1e-6)


def test_poses_that_differ_by_a_symmetry_count_once_unless_asked():
    obj, table = object_db("peg"), env_db("table")
    merged = plan_place(obj, table, np.eye(4), np.zeros(3), top=50, radius=0.05)
    kept = plan_place(obj, table, np.eye(4), np.zeros(3), top=50, radius=0.05,
                      params=replace(PlaceParams(), merge_symmetric=False))
    assert len(kept.placements) > len(merged.placements)
    # Every pose kept apart is one of the merged placements turned by a symmetry: same space filled.
    hull = trimesh.Trimesh(obj.mesh.vertices, obj.mesh.faces).convex_hull.vertices
    merged_hulls = [hull @ p.T_world_object[:3, :3].T + p.T_world_object[:3, 3] for p in merged.placements]
    for p in kept.placements:
        h = hull @ p.T_world_object[:3, :3].T + p.T_world_object[:3, 3]
        assert any(np.linalg.norm(h[:, None] - m[None], axis=2).min(axis=1).max() < 1e-3 for m in merged_hulls)

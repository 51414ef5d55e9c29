"""Grasp databases DG_r, DG_l: the hand model and the candidates, checked with python-fcl (not coal)."""

import json

import fcl
import h5py
import numpy as np
import pytest
import trimesh

from dualarm_cli.geometry.clusters import cluster_mesh
from dualarm_cli.grasping.candidates import ANTIPODAL, PLANAR, plan_grasps
from dualarm_cli.robot.hand import load_hand
from dualarm_cli.robot.model import load_robot
from dualarm_cli.io.robotfile import SIDES, load_robot_spec
from dualarm_cli.params import ClusterParams, GraspParams
from dualarm_cli.part import Part
from conftest import OBJECTS, ROOT

FEW = GraspParams(max_grasps=200)


@pytest.fixture(scope="module")
def hands():
    spec = load_robot_spec("baxter")
    return {side: load_hand(load_robot(spec), side) for side in SIDES}


def mesh_and_clusters(mesh):
    v, f = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)
    return v, f, cluster_mesh(v, f, "object", ClusterParams())


def fcl_mesh(v, f):
    m = fcl.BVHModel()
    m.beginModel(len(v), len(f))
    m.addSubModel(v, f)
    m.endModel()
    return fcl.CollisionObject(m, fcl.Transform())


def fcl_shape(shape, T):
    if shape.kind == "box":
        g = fcl.Box(*(2 * shape.size))
    elif shape.kind == "cylinder":
        g = fcl.Cylinder(shape.size[0], 2 * shape.size[1])
    elif shape.kind == "sphere":
        g = fcl.Sphere(shape.size[0])
    else:
        raise AssertionError(f"unexpected hand shape {shape.kind}")
    return fcl.CollisionObject(g, fcl.Transform(T[:3, :3], T[:3, 3]))


def collide(a, b):
    return fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


def distance(a, b):
    return fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult())


def shapes_at(hand, T_object_tool, width):
    return [fcl_shape(s, T_object_tool @ s.T_tool_shape(width)) for s in hand.shapes]


def test_hand_model_matches_the_gripper_facts(hands):
    # names.md: right jaw 6.5..48.2 mm, left 16..57.7 mm; pads close along tool y, approach along z
    assert hands["right"].min_width == pytest.approx(0.0065) and hands["right"].max_width == pytest.approx(0.048166)
    assert hands["left"].min_width == pytest.approx(0.016) and hands["left"].max_width == pytest.approx(0.057666)
    for hand in hands.values():
        np.testing.assert_allclose(hand.closing_axis, [0, 1, 0])
        for width in (hand.min_width, 0.03, hand.max_width):
            plus, minus = (hand.shapes[i] for i in hand.pads)
            # a 1 mm plate between the pads, its face 1 mm inside the jaw, is 1 mm from that pad
            for sign, pad in ((1, plus), (-1, minus)):
                plate = fcl.CollisionObject(fcl.Box(0.2, 0.001, 0.2),
                                            fcl.Transform(np.eye(3), hand.pad_center + [0, sign * (width / 2 - 0.0015), 0]))
                assert distance(fcl_shape(pad, pad.T_tool_shape(width)), plate) == pytest.approx(0.001, abs=1e-5)  # GJK: a few um
        # the pads move apart along the closing axis and not otherwise
        assert hand.shapes[hand.pads[0]].motion @ hand.closing_axis == pytest.approx(0.5)
        assert hand.shapes[hand.pads[1]].motion @ hand.closing_axis == pytest.approx(-0.5)


def test_cube_grasps_on_exactly_three_face_pairs_and_pads_touch(hands):
    v, f, clusters = mesh_and_clusters(trimesh.creation.box(extents=(0.04, 0.04, 0.04)))
    cube = fcl_mesh(v, f)
    opposite = {tuple(sorted((i, j))) for i in range(6) for j in range(6)
                if clusters.normal[i] @ clusters.normal[j] < -0.99}
    assert len(opposite) == 3
    for side, hand in hands.items():
        g = plan_grasps(Part(v, f, 0.0, np.zeros(3)), clusters, hand, FEW)
        assert g.count > 0 and np.all(g.source == PLANAR)
        assert {tuple(sorted(p)) for p in g.clusters.tolist()} == opposite, side
        np.testing.assert_allclose(g.width, 0.04, atol=1e-9)
        assert np.all(np.diff(g.quality) <= 0)                       # best first
        closing = g.T_object_tool[:, :3, :3] @ hand.closing_axis
        np.testing.assert_allclose(np.abs(np.einsum("ni,ni->n", closing, clusters.normal[g.clusters[:, 0]])), 1,
                                   atol=1e-9)
        for T, w in zip(g.T_object_tool, g.width):
            pads = [hand.shapes[i] for i in hand.pads]
            for pad in pads:
                # just open: no penetration, and within 1 mm of the face
                opened = fcl_shape(pad, T @ pad.T_tool_shape(w + 2e-4))
                assert not collide(opened, cube)
                assert distance(opened, cube) <= 1e-3
                # squeezed by 1 mm a side: the pad would enter the face it touches
                assert collide(fcl_shape(pad, T @ pad.T_tool_shape(w - 2e-3)), cube)


def test_stored_grasps_are_collision_free(hands):
    parts = ["l_bracket", "notched_block", "peg", "t_part"]
    for name in parts:
        v, f, clusters = mesh_and_clusters(trimesh.load(OBJECTS / f"{name}.stl"))
        obj = fcl_mesh(v, f)
        for side, hand in hands.items():
            g = plan_grasps(Part(v, f, 0.0, np.zeros(3)), clusters, hand, FEW)
            assert g.count > 0, (name, side)
            for T, w in zip(g.T_object_tool, g.width):
                assert not any(collide(s, obj) for s in shapes_at(hand, T, w + 2e-4)), (name, side)


def test_peg_side_is_grasped_by_the_antipodal_sampler(hands):
    v, f, clusters = mesh_and_clusters(trimesh.load(OBJECTS / "peg.stl"))
    radius = np.max(np.linalg.norm(v[:, :2], axis=1))
    for side, hand in hands.items():
        g = plan_grasps(Part(v, f, 0.0, np.zeros(3)), clusters, hand, FEW)
        side_grasps = g.take(g.source == ANTIPODAL)
        assert side_grasps.count >= 50, side
        closing = side_grasps.T_object_tool[:, :3, :3] @ hand.closing_axis
        assert np.all(np.abs(closing[:, 2]) < 1e-9)                    # across the axis
        r = np.linalg.norm(side_grasps.contacts[..., :2], axis=-1)
        assert np.all(r > 0.95 * radius) and np.all(r <= radius + 1e-9)  # both contacts on the side surface
        # antipodal within the friction cone: the contact line is along the closing axis
        line = side_grasps.contacts[:, 0] - side_grasps.contacts[:, 1]
        np.testing.assert_allclose(np.linalg.norm(line, axis=1), side_grasps.width, rtol=1e-9)


def test_too_wide_cube_builds_with_zero_grasps_and_says_so(dualarm, tmp_path):
    src = tmp_path / "cube10.stl"
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).export(src)
    out = tmp_path / "cube10.h5"
    result = dualarm("build-db", "--object", src, "--out", out)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["grasps_right"] == 0 and summary["grasps_left"] == 0
    assert "no grasp for the right hand" in result.stderr and "no grasp for the left hand" in result.stderr
    with h5py.File(out, "r") as f:
        assert f["/grasps/right/T_object_tool"].shape == (0, 4, 4) and f["/grasps/left/width"].shape == (0,)
        assert f["/regrasp/handover/T_world_object"].shape[0] >= 300
    assert "grasps (right hand): 0" in dualarm("inspect", out).stdout


def test_same_seed_same_grasps_other_seed_other_antipodal_samples(hands):
    v, f, clusters = mesh_and_clusters(trimesh.load(OBJECTS / "peg.stl"))
    a = plan_grasps(Part(v, f, 0.0, np.zeros(3)), clusters, hands["right"], FEW, seed=3)
    b = plan_grasps(Part(v, f, 0.0, np.zeros(3)), clusters, hands["right"], FEW, seed=3)
    c = plan_grasps(Part(v, f, 0.0, np.zeros(3)), clusters, hands["right"], FEW, seed=4)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a.contacts, c.contacts)


def test_pad_geometries_must_name_finger_shapes(tmp_path):
    from dualarm_cli.errors import InputError

    text = (ROOT / "robots" / "baxter.toml").read_text()
    assert 'pad_geometries = ["r_gripper_l_finger_tip_0", "r_gripper_r_finger_tip_0"]' in text
    bad = tmp_path / "baxter_bad.toml"
    bad.write_text(text.replace('"r_gripper_l_finger_tip_0", "r_gripper_r_finger_tip_0"',
                                '"right_wrist_0", "r_gripper_r_finger_tip_0"'))
    with pytest.raises(InputError, match="pad_geometries"):
        load_hand(load_robot(load_robot_spec(str(bad))), "right")
    assert (load_hand(load_robot(load_robot_spec(str(bad))), "left").pads
            == load_hand(load_robot(load_robot_spec("baxter")), "left").pads)


def test_collider_frees_opened_pads_and_catches_squeezed_ones(hands):
    # the separating-plane shortcut (a finger beyond the mesh's extent along the closing axis) must not free a
    # pad that enters the part: the same grasps squeezed by 1 mm a side collide, opened by the clearance they
    # do not (a sphere's planar clusters are caps: their contacts lie on the cap's plane, up to 0.25 mm inside)
    from dualarm_cli.grasping.hand import HandCollider

    v, f, clusters = mesh_and_clusters(trimesh.creation.icosphere(subdivisions=4, radius=0.02))
    for side, hand in hands.items():
        g = plan_grasps(Part(v, f, 0.0, np.zeros(3)), clusters, hand, FEW)
        collider = HandCollider(hand, Part(v, f, 0.0, np.zeros(3)))
        assert not collider.collides(g.T_object_tool, g.width + 2 * FEW.clearance).any(), side
        assert collider.collides(g.T_object_tool, g.width - 2e-3).all(), side


def test_coarse_and_fine_sphere_give_equivalent_grasps(hands):
    # a 4 cm sphere at 1,280 and 20,480 faces: both have far more candidates than are tried (a seeded draw of
    # max_candidates), and the kept grasps are alike in number and in how they cover the sphere
    hand = hands["right"]
    directions = trimesh.creation.icosphere(subdivisions=1).vertices              # 42 directions
    found = {}
    for subdivisions in (3, 5):
        mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.02)
        v, f, clusters = mesh_and_clusters(mesh)
        g = plan_grasps(Part(v, f, 0.0, np.zeros(3)), clusters, hand, FEW)
        contacts = g.contacts.reshape(-1, 3)
        assert np.all(np.abs(np.linalg.norm(contacts, axis=1) - 0.02) < 5e-4)   # on the surface (caps: 0.5 mm)
        np.testing.assert_allclose(g.width, np.linalg.norm(g.contacts[:, 0] - g.contacts[:, 1], axis=1), atol=1e-9)
        unit = contacts / np.linalg.norm(contacts, axis=1, keepdims=True)
        covered = np.mean(np.max(directions @ unit.T, axis=1) > np.cos(np.radians(25)))
        obj = fcl_mesh(v, f)
        opened = g.width + 2 * FEW.clearance
        for T, w in zip(g.T_object_tool[::10], opened[::10]):                  # fingers touch, never enter
            assert not any(collide(s, obj) for s in shapes_at(hand, T, w))
            assert min(distance(fcl_shape(hand.shapes[i], T @ hand.shapes[i].T_tool_shape(w)), obj)
                       for i in hand.pads) <= 1e-3
        found[subdivisions] = (g.count, covered)
    (n_coarse, c_coarse), (n_fine, c_fine) = found[3], found[5]
    assert n_coarse == n_fine == FEW.max_grasps
    assert c_coarse >= 0.9 and c_fine >= 0.9 and abs(c_coarse - c_fine) <= 0.1, found

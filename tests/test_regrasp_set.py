"""The regrasp set DP: every stored entry re-checked by FK, a collision query or python-fcl."""

import fcl
import h5py
import numpy as np
import pytest
import trimesh

from dualarm_cli.builder import build_object_database
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import SIDES, load_robot_spec
from dualarm_cli.planning.regrasp_set import handover_poses, hands_free_table, rest_poses
from dualarm_cli.db.regrasp import unpack_bits
from dualarm_cli.robot.hand import load_hand
from dualarm_cli.params import GraspParams, RegraspParams
from dualarm_cli.part import Part
from dualarm_cli.robot.collision import CollisionChecker
from dualarm_cli.robot.model import load_robot
from conftest import OBJECTS


@pytest.fixture(scope="module")
def spec():
    return load_robot_spec("baxter")


@pytest.fixture(scope="module")
def cube_db(tmp_path_factory, spec, small_build_params):
    path = tmp_path_factory.mktemp("cube") / "cube.stl"
    trimesh.creation.box(extents=(0.04, 0.04, 0.04)).export(path)
    return build_object_database(load_mesh(path), spec, params=small_build_params)


def fcl_shape(shape, T):
    g = {"box": lambda: fcl.Box(*(2 * shape.size)), "cylinder": lambda: fcl.Cylinder(shape.size[0], 2 * shape.size[1]),
         "sphere": lambda: fcl.Sphere(shape.size[0])}[shape.kind]()
    return fcl.CollisionObject(g, fcl.Transform(T[:3, :3], T[:3, 3]))


def hand_objects(hand, T_object_tool, width):
    return [fcl_shape(s, T_object_tool @ s.T_tool_shape(width)) for s in hand.shapes]


def test_default_handover_poses_cover_the_shared_workspace():
    params = RegraspParams()
    T = handover_poses(params)
    assert len(T) >= 300
    R = T[:, :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1, atol=1e-12)
    lo = np.subtract(params.handover_center, params.handover_half_extent)
    hi = np.add(params.handover_center, params.handover_half_extent)
    assert np.all(T[:, :3, 3] >= lo - 1e-12) and np.all(T[:, :3, 3] <= hi + 1e-12)
    assert len(np.unique(np.round(T[:, :3, :].reshape(len(T), -1), 9), axis=0)) == len(T)   # all distinct


def test_reachability_entries_are_confirmed_by_fk_and_collision(cube_db, spec):
    robot = load_robot(spec)
    dp, grasps = cube_db.regrasp, cube_db.grasps
    checker = CollisionChecker(robot, object_mesh=(cube_db.mesh.vertices, cube_db.mesh.faces))
    clearance = cube_db.attrs["grasp.clearance"]
    for side in SIDES:
        reach, arm = dp.reach[side], robot.arms[side]
        assert reach.count >= 100, side
        assert reach.indptr[0] == 0 and reach.indptr[-1] == reach.count and np.all(np.diff(reach.indptr) >= 0)
        pose_of = np.repeat(np.arange(len(dp.T_world_object)), np.diff(reach.indptr))
        g = reach.grasp
        T_target = dp.T_world_object[pose_of] @ grasps[side].T_object_tool[g]
        for q, T in zip(reach.q, T_target):                        # pinocchio FK, not the IK's own chain
            T_fk = arm.fk(q)
            assert np.linalg.norm(T_fk[:3, 3] - T[:3, 3]) <= 1e-4
            assert np.arccos(np.clip((np.trace(T_fk[:3, :3].T @ T[:3, :3]) - 1) / 2, -1, 1)) <= 1e-3
            assert np.all(q >= arm.lower - 1e-9) and np.all(q <= arm.upper + 1e-9)
        q_full = robot.configuration({side: reach.q}, width={side: grasps[side].width[g] + 2 * clearance})
        # the whole robot, every SRDF pair and the object, fingers of this hand excepted
        assert not checker.collides(q_full, dp.T_world_object[pose_of], holding=(side,)).any()


def test_free_hand_pairs_are_free_by_python_fcl(cube_db, spec):
    dp, grasps = cube_db.regrasp, cube_db.grasps
    hands = {side: load_hand(load_robot(spec), side) for side in SIDES}
    free = dp.pairs_free()
    assert free.shape == (grasps["right"].count, grasps["left"].count)
    assert free.any() and not free.all()
    clearance = cube_db.attrs["grasp.clearance"]
    shapes = {side: [hand_objects(hands[side], T, w + 2 * clearance)
                     for T, w in zip(grasps[side].T_object_tool, grasps[side].width)] for side in SIDES}
    request = fcl.CollisionRequest()
    for i, j in zip(*np.nonzero(free)):
        for a in shapes["right"][i]:
            for b in shapes["left"][j]:
                assert fcl.collide(a, b, request, fcl.CollisionResult()) == 0, (i, j)
    # two hands on the same grasp (the hands are alike but for the pads) always collide
    same = hands_free_table({"right": hands["right"], "left": hands["right"]},
                            {"right": grasps["right"], "left": grasps["right"]}, GraspParams(clearance=clearance))
    assert not np.diag(same).any()


def test_rest_poses_of_a_box(spec, cube_db):
    box = trimesh.creation.box(extents=(0.02, 0.04, 0.10))
    T, margin = rest_poses(Part(np.asarray(box.vertices), np.asarray(box.faces), 0.0, np.zeros(3)))
    assert len(T) == 6
    np.testing.assert_allclose(np.sort(margin), [0.01, 0.01, 0.01, 0.01, 0.02, 0.02], atol=1e-12)
    for T_plane_object in T:
        v = trimesh.transform_points(box.vertices, T_plane_object)
        assert v[:, 2].min() == pytest.approx(0, abs=1e-12)
        np.testing.assert_allclose(T_plane_object[:2, 3], 0, atol=1e-12)       # centre of mass above the origin
        assert np.sum(np.abs(v[:, 2]) < 1e-9) == 4                            # resting on a face
    # a leaning prism (sheared box) whose centre of mass overhangs its end faces rests on its sides only
    leaning = box.copy()
    leaning.vertices[:, 0] += 1.5 * leaning.vertices[:, 2]
    T, margin = rest_poses(Part(np.asarray(leaning.vertices), np.asarray(leaning.faces), 0.0, leaning.center_mass))
    ends = np.einsum("kij,j->ki", T[:, :3, :3], [0.0, 0.0, 1.0])[:, 2]     # object z in the plane frame
    assert len(T) == 4 and np.all(np.abs(ends) < 0.9) and margin.min() > 0
    # the stored rests and the hand clearance above the plane
    dp = cube_db.regrasp
    assert len(dp.T_plane_object) == 6
    plane = fcl.CollisionObject(fcl.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0), fcl.Transform())

    clearance = cube_db.attrs["grasp.clearance"]
    for side in SIDES:
        hand, g = load_hand(load_robot(spec), side), cube_db.grasps[side]
        free = unpack_bits(dp.rest_free[side], g.count)
        assert free.any() and not free.all()
        for k, T_plane_object in enumerate(dp.T_plane_object):
            for i in range(g.count):
                hits = [fcl.collide(s, plane, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
                        for s in hand_objects(hand, T_plane_object @ g.T_object_tool[i], g.width[i] + 2 * clearance)]
                assert free[k, i] == (not any(hits)), (side, k, i)


def test_database_identical_for_1_and_2_workers_and_same_seed(dualarm, tmp_path, small_params):
    src = tmp_path / "peg.stl"
    src.write_bytes((OBJECTS / "peg.stl").read_bytes())
    outs = {}
    for name, workers, seed in (("w1", 1, 5), ("w2", 2, 5), ("again", 2, 5), ("other", 2, 6)):
        outs[name] = tmp_path / f"{name}.h5"
        result = dualarm("build-db", "--object", src, "--out", outs[name], "--workers", workers, "--seed", seed,
                         "--params", small_params)
        assert result.returncode == 0, result.stderr

    def datasets(path):
        out = {}
        with h5py.File(path, "r") as f:
            f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
        return out

    base = datasets(outs["w1"])
    assert "regrasp/handover/right/q" in base and "grasps/left/T_object_tool" in base
    for name in ("w2", "again"):
        other = datasets(outs[name])
        assert other.keys() == base.keys()
        for key in base:
            np.testing.assert_array_equal(other[key], base[key], err_msg=f"{name}: {key}")
    assert outs["w2"].read_bytes() == outs["again"].read_bytes()          # same command, same bytes
    assert outs["w1"].read_bytes() == outs["w2"].read_bytes()             # whatever the number of workers
    assert not np.array_equal(datasets(outs["other"])["grasps/right/contacts"], base["grasps/right/contacts"])


def test_bad_params_file_is_one_line_error(dualarm, tmp_path):
    src = tmp_path / "cube.stl"
    trimesh.creation.box(extents=(0.04, 0.04, 0.04)).export(src)
    for text, words in (("[regrasp]\nhandover_grd = [1, 1, 1]\n", ("handover_grd", "known")),
                        ("[grasps]\nmax_grasps = 3\n", ("[grasps]", "[grasp]")),
                        ("[regrasp]\nhandover_grid = [1, 1]\n", ("handover_grid",)),
                        ("[grasp\n", ("malformed TOML",)),
                        ("[grasp]\nrotations = 7.9\n", ("rotations", "7.9")),
                        ("[grasp]\nmax_grasps = true\n", ("max_grasps",))):
        params = tmp_path / "p.toml"
        params.write_text(text)
        result = dualarm("build-db", "--object", src, "--out", tmp_path / "o.h5", "--params", params)
        assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
        line = result.stderr.strip()
        assert line.startswith("Error: --params") and "\n" not in line, line
        for word in words:
            assert word in line, (word, line)

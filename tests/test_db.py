"""HDF5 databases: exact round trip, atomic writes, refusals of the wrong kind, schema or robot."""

import dataclasses

import h5py
import numpy as np
import pytest
import trimesh

from dualarm_cli.builder import build_environment_database, build_object_database
from dualarm_cli.db import schema
from dualarm_cli.db.hdf5 import read_database, write_database
from dualarm_cli.errors import InputError
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import load_robot_spec


@pytest.fixture(scope="module")
def cube_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "cube.stl"
    trimesh.creation.box(extents=(0.04, 0.04, 0.04)).export(path)
    return path


@pytest.fixture(scope="module")
def baxter():
    return load_robot_spec("baxter")


def test_round_trip_is_exact(tmp_path, cube_file, baxter, small_build_params):
    db = build_object_database(load_mesh(cube_file), baxter, mass=0.3, params=small_build_params)
    out = write_database(tmp_path / "cube.h5", db)
    back = read_database(out, "object", robot=baxter)
    assert back.kind == "object"
    for name in ("vertices", "faces", "com"):
        np.testing.assert_array_equal(getattr(back.mesh, name), getattr(db.mesh, name))
    assert back.mesh.mass == 0.3
    for name, a, b in zip(db.clusters._fields, db.clusters, back.clusters):
        assert a.dtype == b.dtype, name
        np.testing.assert_array_equal(a, b, err_msg=name)
    for key, value in db.attrs.items():
        assert back.attrs[key] == value, key
    assert back.attrs["schema_version"] == schema.SCHEMA_VERSION


def test_contract_datasets_open_with_plain_h5py(tmp_path, cube_file, baxter, small_build_params):
    out = write_database(tmp_path / "cube.h5", build_object_database(load_mesh(cube_file), baxter, params=small_build_params))
    with h5py.File(out, "r") as f:
        F = f["/mesh/faces"].shape[0]
        C = f["/clusters/area"].shape[0]
        assert f["/mesh/vertices"].dtype == np.float64 and f["/mesh/faces"].dtype == np.int64
        assert f["/clusters/face_cluster"].shape == (F,) and f["/clusters/face_cluster"].dtype == np.int64
        assert f["/clusters/normal"].shape == (C, 3) and f["/clusters/offset"].shape == (C,)
        assert f["/clusters/centroid"].shape == (C, 3)
        assert f["/clusters/convexity"].dtype == np.int8 and f["/clusters/contacting"].dtype == bool
        assert f["/mesh"].attrs["mass"] > 0 and f["/mesh"].attrs["com"].shape == (3,)
        for key in ("schema_version", "kind", "mesh_sha256", "robot_sha256", "dualarm_version"):
            assert key in f.attrs


def test_same_build_twice_gives_the_same_bytes(tmp_path, cube_file, baxter, small_build_params):
    a = write_database(tmp_path / "a.h5", build_object_database(load_mesh(cube_file), baxter, params=small_build_params))
    b = write_database(tmp_path / "b.h5", build_object_database(load_mesh(cube_file), baxter, params=small_build_params))
    assert a.read_bytes() == b.read_bytes()


def test_wrong_kind_is_refused(tmp_path, cube_file, baxter, small_build_params):
    env = write_database(tmp_path / "env.h5", build_environment_database(load_mesh(cube_file)))
    with pytest.raises(InputError, match="environment database"):
        read_database(env, "object")
    obj = write_database(tmp_path / "obj.h5", build_object_database(load_mesh(cube_file), baxter, params=small_build_params))
    with pytest.raises(InputError, match="object database"):
        read_database(obj, "environment")


def test_other_schema_and_other_robot_are_refused(tmp_path, cube_file, baxter, small_build_params):
    out = write_database(tmp_path / "obj.h5", build_object_database(load_mesh(cube_file), baxter, params=small_build_params))
    with h5py.File(out, "r+") as f:
        f.attrs["robot_sha256"] = "0" * 64
    with pytest.raises(InputError, match="rebuild"):
        read_database(out, "object", robot=baxter)
    with h5py.File(out, "r+") as f:
        f.attrs["schema_version"] = schema.SCHEMA_VERSION + 1
    with pytest.raises(InputError, match="schema"):
        read_database(out, "object")


def test_changed_source_mesh_or_altered_data_is_refused(tmp_path, baxter, small_build_params):
    src = tmp_path / "part.stl"
    trimesh.creation.box(extents=(0.03, 0.04, 0.05)).export(src)
    out = write_database(tmp_path / "obj.h5", build_object_database(load_mesh(src), baxter, params=small_build_params))
    with h5py.File(out, "r+") as f:
        f["/mesh/vertices"][0, 0] += 1e-3
    with pytest.raises(InputError, match="hash"):
        read_database(out, "object")
    out = write_database(tmp_path / "obj.h5", build_object_database(load_mesh(src), baxter, params=small_build_params))
    trimesh.creation.box(extents=(0.03, 0.04, 0.06)).export(src)
    with pytest.raises(InputError, match="changed"):
        read_database(out, "object")


def test_interrupted_write_leaves_the_old_file(tmp_path, cube_file, baxter, monkeypatch, small_build_params):
    db = build_object_database(load_mesh(cube_file), baxter, params=small_build_params)
    out = write_database(tmp_path / "obj.h5", db)
    before = out.read_bytes()

    def interrupted(f, db):
        f.create_dataset("/partial", data=np.zeros(10))
        raise KeyboardInterrupt

    monkeypatch.setattr("dualarm_cli.db.hdf5._write", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_database(out, dataclasses.replace(db, attrs={**db.attrs, "build.seed": 7}))
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["obj.h5"]


def test_written_database_has_the_usual_file_mode(tmp_path, cube_file):
    import os
    mask = os.umask(0o022)
    try:
        out = write_database(tmp_path / "mode.h5", build_environment_database(load_mesh(cube_file)))
    finally:
        os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o644


def test_a_part_derives_its_hull_once_and_shares_it(cube_file):
    import pickle

    part = load_mesh(cube_file)
    assert part.mass == pytest.approx(0.04 ** 3 * 2700.0) and part.source.com_source == "mesh"
    hull = part.hull
    assert part.hull is hull and len(hull.vertices) == 8            # computed once, then kept
    heavier = part.but(mass=1.0)
    assert heavier.mass == 1.0 and heavier.hull is hull              # the same mesh shares its derived views
    back = pickle.loads(pickle.dumps(heavier))                       # a worker gets the fields, not the BVH
    assert "hull" not in back.__dict__ and back.mass == 1.0
    np.testing.assert_array_equal(back.vertices, part.vertices)
    with pytest.raises(AssertionError):
        part.but(vertices=part.vertices[::-1])


def test_a_database_records_the_friction_of_the_pads_and_of_the_supports(tmp_path, cube_file, baxter,
                                                                          small_build_params):
    env = read_database(write_database(tmp_path / "env.h5", build_environment_database(load_mesh(cube_file))),
                        "environment")
    assert env.attrs["contact.friction"] == 0.5 and "cluster.support_cone_angle" not in env.attrs
    obj = build_object_database(load_mesh(cube_file), baxter, params=small_build_params)
    assert obj.pad_friction == obj.attrs["grasp.pad_friction"] == 0.5

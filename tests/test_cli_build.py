"""`dualarm build-db` and `dualarm inspect` end to end, including every bad input of the foundation issue."""

import ctypes
import json
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest
import trimesh

from conftest import ROOT, assert_input_error, run_cli


@pytest.fixture
def box_stl(tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(0.02, 0.04, 0.10)).export(path)
    return path


def test_build_object_and_environment_then_inspect(dualarm, tmp_path, box_stl, small_params):
    out = tmp_path / "box.h5"
    result = dualarm("build-db", "--object", box_stl, "--out", out, "--mass", 0.25, "--params", small_params)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["kind"] == "object" and summary["clusters"] == 6 and summary["faces"] == 12
    with h5py.File(out, "r") as f:
        assert f.attrs["kind"] == "object" and f["/mesh"].attrs["mass"] == 0.25
    text = dualarm("inspect", out)
    assert text.returncode == 0, text.stderr
    assert "object database" in text.stdout and "6 Contacting" in text.stdout and "baxter" in text.stdout
    as_json = json.loads(dualarm("inspect", out, "--json").stdout)
    assert as_json["counts"]["convex"] == 6 and as_json["attrs"]["mass_given"]

    env = tmp_path / "env.h5"
    result = dualarm("build-db", "--environment", box_stl, "--out", env)
    assert result.returncode == 0, result.stderr
    assert "environment database" in dualarm("inspect", env).stdout


def test_scale_is_applied(dualarm, tmp_path, small_params):
    src = tmp_path / "mm.stl"
    trimesh.creation.box(extents=(20.0, 40.0, 100.0)).export(src)
    out = tmp_path / "mm.h5"
    assert dualarm("build-db", "--object", src, "--out", out, "--scale", 0.001, "--params", small_params).returncode == 0
    with h5py.File(out, "r") as f:
        extents = np.ptp(f["/mesh/vertices"][()], axis=0)
    np.testing.assert_allclose(sorted(extents), [0.02, 0.04, 0.10], atol=1e-12)


def test_missing_file(dualarm, tmp_path):
    assert_input_error(dualarm("build-db", "--object", tmp_path / "nope.stl", "--out", tmp_path / "o.h5"),
                       "nope.stl", "no such file")


def test_directory_as_mesh(dualarm, tmp_path):
    assert_input_error(dualarm("build-db", "--object", tmp_path, "--out", tmp_path / "o.h5"), "is a directory")


def test_empty_and_unreadable_meshes(dualarm, tmp_path):
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    assert_input_error(dualarm("build-db", "--object", empty, "--out", tmp_path / "o.h5"), "empty.stl")
    junk = tmp_path / "junk.obj"
    junk.write_text("this is not a mesh\n")
    assert_input_error(dualarm("build-db", "--object", junk, "--out", tmp_path / "o.h5"), "junk.obj")
    unknown = tmp_path / "part.xyz123"
    unknown.write_text("1 2 3\n")
    assert_input_error(dualarm("build-db", "--object", unknown, "--out", tmp_path / "o.h5"), "part.xyz123")


def _without_permission_override():
    """For a subprocess run as root: drop the capabilities that let root ignore file permissions
    (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH) from the bounding set, so that after exec root is held to a
    file's mode bits like any user (CI machines often run as root)."""
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2):                                 # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(24, cap, 0, 0, 0) != 0:          # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def run_held_to_permissions(*args):
    """``dualarm ARGS`` as a user to whom permissions apply: as is, or as root without the override."""
    if os.geteuid() != 0:
        return run_cli(*args)
    try:
        return subprocess.run([sys.executable, "-m", "dualarm_cli", *map(str, args)], capture_output=True, text=True,
                              cwd=ROOT, timeout=300, preexec_fn=_without_permission_override)
    except subprocess.SubprocessError as exc:
        pytest.skip(f"cannot drop root's permission override here ({exc})")


def test_unreadable_permissions(tmp_path, box_stl):
    box_stl.chmod(0)
    # click's own check of --object answers first ("is not readable"); either way one line naming the file
    assert_input_error(run_held_to_permissions("build-db", "--object", box_stl, "--out", tmp_path / "o.h5"),
                       "box.stl", "readable")


def test_nan_vertices(dualarm, tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 0.05 0 0\nv nan 0.05 0\nv 0 0 0.05\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    assert_input_error(dualarm("build-db", "--object", path, "--out", tmp_path / "o.h5"), "nan.obj", "NaN")


@pytest.mark.parametrize("size", [50.0, 0.001])
def test_wrong_units(dualarm, tmp_path, size):
    path = tmp_path / "units.stl"
    trimesh.creation.box(extents=(size, size, size)).export(path)
    assert_input_error(dualarm("build-db", "--object", path, "--out", tmp_path / "o.h5"), "units.stl", "--scale")


def test_non_watertight_mesh_is_accepted_with_a_note(dualarm, tmp_path, small_params):
    mesh = trimesh.creation.box(extents=(0.02, 0.04, 0.10))
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)
    path = tmp_path / "open.stl"
    mesh.export(path)
    out = tmp_path / "open.h5"
    result = dualarm("build-db", "--object", path, "--out", out, "--params", small_params)
    assert result.returncode == 0, result.stderr
    assert "not watertight" in result.stderr and "convex hull" in result.stderr
    with h5py.File(out, "r") as f:
        np.testing.assert_allclose(f["/mesh"].attrs["com"], [0, 0, 0], atol=1e-9)
        assert f.attrs["mesh_com_source"] == "convex_hull"


def test_unwritable_output(dualarm, tmp_path, box_stl):
    assert_input_error(dualarm("build-db", "--object", box_stl, "--out", tmp_path / "no" / "such" / "o.h5"),
                       "does not exist")
    assert_input_error(dualarm("build-db", "--object", box_stl, "--out", tmp_path), "is a directory")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert_input_error(run_held_to_permissions("build-db", "--object", box_stl, "--out", locked / "o.h5"), "cannot write")


def test_database_of_the_wrong_kind(dualarm, tmp_path, box_stl):
    env = tmp_path / "env.h5"
    assert dualarm("build-db", "--environment", box_stl, "--out", env).returncode == 0
    from dualarm_cli.db.hdf5 import read_database
    from dualarm_cli.errors import InputError
    with pytest.raises(InputError, match="environment database"):
        read_database(env, "object")
    not_db = tmp_path / "plain.h5"
    with h5py.File(not_db, "w") as f:
        f["x"] = 1
    assert_input_error(dualarm("inspect", not_db), "not a dualarm database")
    assert_input_error(dualarm("inspect", box_stl), "not an HDF5 file")
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(env.read_bytes()[:4000])
    assert_input_error(dualarm("inspect", truncated), "truncated.h5", "rebuild")


def test_usage_errors_are_one_line(dualarm, tmp_path, box_stl):
    assert_input_error(dualarm("build-db", "--out", tmp_path / "o.h5"), "exactly one of")
    assert_input_error(dualarm("build-db", "--object", box_stl), "--out")
    assert_input_error(dualarm("build-db", "--environment", box_stl, "--robot", "baxter", "--out", tmp_path / "o.h5"),
                       "object databases only")
    assert_input_error(dualarm("build-db", "--object", box_stl, "--robot", "nosuchrobot", "--out", tmp_path / "o.h5"),
                       "nosuchrobot", "baxter")


def test_help_on_every_command(dualarm):
    for command in ([], ["build-db"], ["inspect"]):
        result = dualarm(*command, "--help")
        assert result.returncode == 0 and "Usage" in result.stdout


def test_inconsistent_winding_is_repaired(dualarm, tmp_path, small_params):
    mesh = trimesh.creation.box(extents=(0.02, 0.04, 0.10))
    faces = mesh.faces.copy()
    faces[[0, 5]] = faces[[0, 5], ::-1]                       # two faces wound inwards
    path = tmp_path / "flipped.stl"
    trimesh.Trimesh(mesh.vertices, faces, process=False).export(path)
    out = tmp_path / "flipped.h5"
    result = dualarm("build-db", "--object", path, "--out", out, "--params", small_params)   # the clusters: a small build
    assert result.returncode == 0, result.stderr
    assert "re-oriented" in result.stderr
    with h5py.File(out, "r") as f:
        normals, centroids = f["/clusters/normal"][()], f["/clusters/centroid"][()]
        assert len(normals) == 6 and np.all(f["/clusters/convexity"][()] == 1)
        assert np.all(np.einsum("ij,ij->i", normals, centroids) > 0)   # every normal points out


@pytest.mark.parametrize("old, new", [("min_width = 0.0065", 'min_width = "3cm"'),
                                      ("closing_axis = [0.0, 1.0, 0.0]    # tool frame", "closing_axis = [0, 0, 0]"),
                                      ("right_s0 = 0.08", 'right_s0 = "x"')])
def test_malformed_robot_description_is_one_line(dualarm, tmp_path, box_stl, old, new):
    text = (ROOT / "robots" / "baxter.toml").read_text()
    assert old in text
    robot = tmp_path / "robot.toml"
    robot.write_text(text.replace(old, new))
    assert_input_error(dualarm("build-db", "--object", box_stl, "--robot", robot, "--out", tmp_path / "o.h5"),
                       "robot.toml")


@pytest.mark.parametrize("text, words", [
    ("[fixtures]\nx = 1\n", ["unknown table [fixtures]", "[cluster]"]),
    ("[grasp]\nmax_grasp = 10\n", ["[grasp] has no parameter 'max_grasp'", "max_grasps"]),
    ("[grasp]\nmax_grasps = 7.9\n", ["[grasp] max_grasps = 7.9", "like 500"]),
    ("[grasp]\nfriction = 0.4\n", ["'friction' (now [grasp] pad_friction)"]),
    ("[cluster]\nsupport_cone_angle = 0.4\n", ["'support_cone_angle' (now [contact] friction"]),
    ("[contact]\nband = 0.001\n", ["[contact] has no parameter 'band'", "known: friction"]),
    ("[grasp\n", ["malformed TOML"]),
])
def test_a_bad_params_file_names_the_table_and_the_parameter(dualarm, tmp_path, box_stl, text, words):
    params = tmp_path / "p.toml"
    params.write_text(text)
    result = dualarm("build-db", "--object", box_stl, "--out", tmp_path / "x.h5", "--params", params)
    assert_input_error(result, str(params), *words)
    assert not (tmp_path / "x.h5").exists()


def test_the_contact_friction_of_a_params_file_sets_which_faces_support(dualarm, tmp_path):
    """[contact] friction is the cone of the Contacting tag: a slab's top tilted 20 deg supports a part with
    friction 0.5 (cone 26.6 deg), not with 0.2 (11.3 deg); recorded as contact.friction."""
    slab = trimesh.creation.box([0.3, 0.3, 0.05])
    slab.apply_transform(trimesh.transformations.rotation_matrix(np.radians(20.0), [1.0, 0.0, 0.0]))
    slab.export(tmp_path / "slab.stl")
    contacting = {}
    for mu in (0.5, 0.2):
        params = tmp_path / f"p{mu}.toml"
        params.write_text(f"[contact]\nfriction = {mu}\n")
        out = tmp_path / f"slab{mu}.h5"
        result = dualarm("build-db", "--environment", tmp_path / "slab.stl", "--out", out, "--params", params)
        assert result.returncode == 0, result.stderr
        contacting[mu] = json.loads(result.stdout)["contacting"]
        with h5py.File(out) as f:
            assert f.attrs["contact.friction"] == mu
    assert contacting[0.5] == contacting[0.2] + 1, contacting

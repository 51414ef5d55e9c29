"""Databases edited with h5py, as the hostile-input run of issue 24 did: every reader (inspect, plan-place,
plan-pickplace) exits 2 with one line naming the dataset, and any edit that keeps the layout valid is caught by
the hash over every dataset and attribute."""

import shutil

import h5py
import numpy as np
import pytest

from conftest import DEMO_SCENE, assert_input_error, bar_and_tray, run_cli


@pytest.fixture(scope="module")
def built(tmp_path_factory, small_params):
    return bar_and_tray(tmp_path_factory, small_params)


def replace(f, name, data):
    """The dataset ``name`` written anew with ``data`` (its attributes kept)."""
    attrs = dict(f[name].attrs)
    del f[name]
    f[name] = data
    f[name].attrs.update(attrs)


def scaled_rotation(f):
    T = f["/regrasp/rest/T_plane_object"][()]
    T[1, :3, :3] *= 2.0
    replace(f, "/regrasp/rest/T_plane_object", T)


def set_item(name, index, value):
    def edit(f):
        data = f[name][()]
        data[index] = value
        f[name][...] = data
    return edit


EDITS = {   # what the run did -> (the edit, the words the one Error: line must hold)
    "pose of the wrong shape": (lambda f: replace(f, "/regrasp/handover/T_world_object",
                                                  f["/regrasp/handover/T_world_object"][:, :, :3]),
                                ["/regrasp/handover/T_world_object", "shape (12, 4, 3)", "M=12"]),
    "pose of the wrong dtype": (lambda f: replace(f, "/grasps/right/T_object_tool",
                                                  f["/grasps/right/T_object_tool"][()].astype(np.int64)),
                                ["/grasps/right/T_object_tool", "int64", "floats"]),
    "grasp index past the table": (set_item("/regrasp/handover/right/grasp", 0, 60),
                                   ["/regrasp/handover/right/grasp", "60", "0..59"]),
    "negative CSR pointer": (set_item("/regrasp/handover/left/indptr", 3, -4),
                             ["/regrasp/handover/left/indptr", "never decrease"]),
    "CSR pointers that decrease": (set_item("/regrasp/handover/left/indptr", 1, 150),
                                   ["/regrasp/handover/left/indptr", "never decrease"]),
    "strings where vertices belong": (lambda f: replace(f, "/mesh/vertices", np.array([b"x"] * 24).reshape(8, 3)),
                                      ["/mesh/vertices", "floats"]),
    "NaN handover pose": (set_item("/regrasp/handover/T_world_object", (2, 0, 3), np.nan),
                          ["/regrasp/handover/T_world_object", "nan", "(2, 0, 3)", "finite"]),
    "centre of mass of length 7": (lambda f: f["/mesh"].attrs.__setitem__("com", np.zeros(7)),
                                   ["/mesh attribute com", "shape (7,)", "(3,)"]),
    "NaN mass": (lambda f: f["/mesh"].attrs.__setitem__("mass", np.nan), ["/mesh attribute mass", "finite"]),
    "negative mass": (lambda f: f["/mesh"].attrs.__setitem__("mass", -0.1), ["/mesh attribute mass", "positive"]),
    "NaN width": (set_item("/grasps/left/width", 5, np.nan), ["/grasps/left/width", "(5,)"]),
    "inf tool pose": (set_item("/grasps/left/T_object_tool", (0, 1, 3), np.inf), ["/grasps/left/T_object_tool", "inf"]),
    "NaN handover configuration": (set_item("/regrasp/handover/left/q", (7, 2), np.nan),
                                   ["/regrasp/handover/left/q", "(7, 2)"]),
    "face past the vertices": (set_item("/mesh/faces", (3, 1), 8), ["/mesh/faces", "0..7"]),
    "cluster id past the clusters": (set_item("/clusters/face_cluster", 0, 6), ["/clusters/face_cluster", "0..5"]),
    "boundary loops out of order": (set_item("/clusters/boundary_loop_start", 2, 1),
                                    ["/clusters/boundary_loop_start", "from 0 to 24"]),
    "bit table of the wrong width": (lambda f: replace(f, "/regrasp/hands_free", f["/regrasp/hands_free"][:, :7]),
                                     ["/regrasp/hands_free", "N_left/8=8"]),
    "grasp count that disagrees": (lambda f: f["/regrasp/hands_free"].attrs.__setitem__("n_left", 59),
                                   ["/regrasp/hands_free attribute n_left", "59", "60 grasps"]),
    "a dataset gone": (lambda f: f.__delitem__("/grasps/right/depth"), ["/grasps/right/depth", "missing"]),
    "a pose that is not rigid": (scaled_rotation, ["/regrasp/rest/T_plane_object", "[1]", "not a rigid pose"]),
}


def edited(built, tmp_path, edit):
    bar = tmp_path / "bar.h5"
    shutil.copy(built[0], bar)
    with h5py.File(bar, "r+") as f:
        edit(f)
    return bar


@pytest.mark.parametrize("case", sorted(EDITS))
def test_inspect_names_the_edited_dataset(built, tmp_path, case):
    edit, words = EDITS[case]
    bar = edited(built, tmp_path, edit)
    assert_input_error(run_cli("inspect", bar), str(bar), *words, "rebuild")


@pytest.mark.parametrize("case", ["grasp index past the table", "NaN handover pose", "negative CSR pointer"])
def test_planners_refuse_the_edited_database_before_planning(built, tmp_path, case):
    edit, words = EDITS[case]
    bar = edited(built, tmp_path, edit)
    assert_input_error(run_cli("plan-place", "--object-db", bar, "--env-db", built[1], "--point", "0,0,0.01"),
                       "--object-db", *words)
    assert_input_error(run_cli("plan-pickplace", "--object-db", bar, "--scene", DEMO_SCENE,
                               "--start", "0.7,-0.6,-0.16,0,0,0,1", "--goal", "0.7,0.6,-0.16,0,0,0,1"),
                       "--object-db", *words)


def test_an_edited_environment_database_names_its_dataset(built, tmp_path):
    tray = tmp_path / "tray.h5"
    shutil.copy(built[1], tray)
    with h5py.File(tray, "r+") as f:
        set_item("/clusters/normal", (2, 0), np.nan)(f)
    assert_input_error(run_cli("plan-place", "--object-db", built[0], "--env-db", tray, "--point", "0,0,0.01"),
                       "--env-db", "/clusters/normal", "finite")


def every_stored_thing(path):
    """Every dataset name and every attribute (``GROUP@NAME``) of the file, but the digest's own."""
    from dualarm_cli.db.schema import DIGEST_ATTR

    names = []
    with h5py.File(path, "r") as f:
        f.visit(names.append)
        found = [n for n in names if isinstance(f[n], h5py.Dataset)]
        for group in [""] + names:
            found += [f"{group}@{key}" for key in (f[group] if group else f).attrs if key != DIGEST_ATTR]
    return sorted(found)


def nudge(f, name):
    """A change that keeps the layout valid: a number moved by a little, a bit flipped, an index swapped for another
    valid one, a text attribute with a space more."""
    group, _, key = name.partition("@")
    obj = f[group] if group else f
    if key:
        value = obj.attrs[key]
        obj.attrs[key] = (value + " " if isinstance(value, str) else
                          np.logical_not(value) if np.asarray(value).dtype == bool else np.asarray(value) + 1)
        return
    data = obj[()]
    flat = data.reshape(-1)
    if flat.size == 0:
        return
    if data.dtype.kind == "f":
        flat[0] += 1e-9
    elif data.dtype == bool or data.dtype.kind == "u":
        flat[-1] ^= True if data.dtype == bool else 1
    else:
        other = np.flatnonzero(flat != flat[0])
        if len(other):
            flat[[0, other[0]]] = flat[[other[0], 0]]
        else:
            flat[0] -= 1
    obj[...] = data


def test_any_edit_of_any_dataset_or_attribute_is_caught(built, tmp_path):
    """The hash covers every array (the README's promise; schema 4 hashed only /mesh): each of the object database's
    datasets and attributes nudged in turn is refused, by the hash or by the layout check naming it."""
    from dualarm_cli.db.hdf5 import read_database
    from dualarm_cli.errors import InputError

    names = every_stored_thing(built[0])
    assert len([n for n in names if "@" not in n]) == 38 and "@grasp.pad_friction" in names
    caught_by_hash = 0
    for name in names:
        bar = tmp_path / "bar.h5"
        shutil.copy(built[0], bar)
        with h5py.File(bar, "r+") as f:
            nudge(f, name)
        with pytest.raises(InputError) as error:
            read_database(bar, None)
        message = str(error.value)
        named = {"@kind": "not a dualarm database", "@schema_version": "built with database schema"}.get(
            name, name.replace("@", " attribute "))
        assert "recorded hash" in message or named in message, (name, message)
        caught_by_hash += "recorded hash" in message
    assert caught_by_hash >= len(names) - 10


def test_an_unedited_database_still_reads(built):
    result = run_cli("inspect", built[0])
    assert result.returncode == 0 and "schema 5" in result.stdout, result.stderr


def stored_bytes(path):
    """Every dataset of the file with its bytes' offset and length in the file (contiguous storage), by name."""
    spans = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and obj.id.get_offset() is not None and obj.id.get_storage_size():
                spans["/" + name] = (obj.id.get_offset(), obj.id.get_storage_size())
        f.visititems(visit)
    return spans


def test_one_flipped_byte_in_any_dataset_is_refused(built, tmp_path):
    """Corruption below h5py: one bit of one byte flipped in the file, in the middle of each dataset's stored bytes
    in turn (the first, middle and last byte of the largest). Every copy is refused before its data are used."""
    from dualarm_cli.db.hdf5 import read_database
    from dualarm_cli.errors import InputError

    spans = stored_bytes(built[0])
    assert len(spans) >= 30, sorted(spans)     # the bar's datasets (a few empty ones have no storage)
    largest = max(spans, key=lambda name: spans[name][1])
    offsets = [(name, start + size // 2) for name, (start, size) in spans.items()]
    offsets += [(largest, spans[largest][0]), (largest, sum(spans[largest]) - 1)]
    original = built[0].read_bytes()
    for name, offset in offsets:
        data = bytearray(original)
        data[offset] ^= 0x10
        bar = tmp_path / "bar.h5"
        bar.write_bytes(bytes(data))
        with pytest.raises(InputError) as error:
            read_database(bar, None)
        assert "recorded hash" in str(error.value) or name in str(error.value), (name, str(error.value))
    bar.write_bytes(original)
    assert read_database(bar, None).kind == "object"


def test_inspect_refuses_a_flipped_byte_in_the_grasps(built, tmp_path):
    start, size = stored_bytes(built[0])["/grasps/right/T_object_tool"]
    data = bytearray(built[0].read_bytes())
    data[start + size // 3] ^= 0x01
    bar = tmp_path / "bar.h5"
    bar.write_bytes(bytes(data))
    assert_input_error(run_cli("inspect", bar), str(bar), "recorded hash", "rebuild")

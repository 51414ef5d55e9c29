"""The benchmarks rebuild a database as the Makefile's rules would (bench/pickplace.py ``stale``): when it is
missing, unreadable, of another schema version, or older than what it is built from; never a current one."""

import os
import sys
from pathlib import Path

import h5py

from dualarm_cli.db.schema import SCHEMA_VERSION

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from pickplace import stale  # noqa: E402


def test_a_database_is_stale_when_missing_unreadable_of_another_schema_or_older_than_its_sources(tmp_path):
    mesh, db = tmp_path / "part.stl", tmp_path / "part.h5"
    mesh.write_text("solid part\nendsolid part\n")
    assert stale(db, [mesh]) == "missing"
    db.write_bytes(b"not hdf5")
    assert stale(db, [mesh]).startswith("unreadable")
    with h5py.File(db, "w") as f:
        f.attrs["schema_version"] = SCHEMA_VERSION - 1
    assert stale(db, [mesh]) == f"schema {SCHEMA_VERSION - 1}, not {SCHEMA_VERSION}"
    with h5py.File(db, "w") as f:
        f.attrs["schema_version"] = SCHEMA_VERSION
    os.utime(mesh, (db.stat().st_mtime - 10,) * 2)
    assert stale(db, [mesh]) == ""
    os.utime(mesh, (db.stat().st_mtime + 10,) * 2)
    assert stale(db, [mesh]) == "older than part.stl"

"""`build-db --catalogue` on a real Dask LocalCluster of 2 worker processes (no mock): every database is
byte-identical to the one `build-db --object` writes, unchanged databases are kept, a broken mesh is
reported while the others are built, an existing scheduler is used by address, an unreachable one exits 2."""

import json
import shutil
from pathlib import Path

import pytest
from conftest import OBJECTS, ROOT

PARTS = ("bar", "peg")


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    folder = tmp_path_factory.mktemp("catalogue")
    for part in PARTS:
        shutil.copy(OBJECTS / f"{part}.stl", folder / f"{part}.stl")
    (folder / "broken.stl").write_text("solid broken\nendsolid broken\n")
    (folder / "notes.txt").write_text("not a mesh: ignored\n")
    return folder


def lines(result):
    return [json.loads(line) for line in result.stdout.splitlines()]


def test_catalogue_on_a_local_cluster_equals_single_builds(catalogue, small_params, dualarm, tmp_path):
    out = tmp_path / "dbs"
    r = dualarm("build-db", "--catalogue", catalogue, "--robot", "baxter", "--out", out, "--params", small_params,
                "--workers", "2")
    assert r.returncode == 2, r.stderr                         # the broken mesh failed, the others were built
    answers = {Path(a["mesh"]).stem: a for a in lines(r)}
    assert [Path(a["mesh"]).name for a in lines(r)] == ["bar.stl", "broken.stl", "peg.stl"]
    assert answers["broken"]["status"] == "error" and "broken.stl" in answers["broken"]["error"]
    assert "broken.stl" in r.stderr and "Traceback" not in r.stderr
    for part in PARTS:
        assert answers[part]["status"] == "ok" and answers[part]["out"] == str(out / f"{part}.h5")
        single = tmp_path / f"{part}_single.h5"
        one = dualarm("build-db", "--object", catalogue / f"{part}.stl", "--out", single, "--params", small_params)
        assert one.returncode == 0, one.stderr
        assert (out / f"{part}.h5").read_bytes() == single.read_bytes(), part
    # unchanged inputs: kept, not rebuilt (the broken mesh still fails); a changed mesh is rebuilt
    before = (out / "bar.h5").stat().st_mtime_ns
    (catalogue / "broken.stl").unlink()
    shutil.copy(OBJECTS / "square_bar.stl", catalogue / "peg.stl")
    again = dualarm("build-db", "--catalogue", catalogue, "--out", out, "--params", small_params, "--workers", "1")
    assert again.returncode == 0, again.stderr
    status = {Path(a["mesh"]).stem: a["status"] for a in lines(again)}
    assert status == {"bar": "kept", "peg": "ok"}
    assert (out / "bar.h5").stat().st_mtime_ns == before
    shutil.copy(OBJECTS / "peg.stl", catalogue / "peg.stl")


def test_catalogue_on_an_existing_scheduler(catalogue, small_params, dualarm, tmp_path):
    from dask.distributed import LocalCluster

    listing = tmp_path / "parts.txt"
    listing.write_text(f"# one mesh a line, relative to this file\n{catalogue / 'bar.stl'}\n")
    with LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster:
        r = dualarm("build-db", "--catalogue", listing, "--out", tmp_path / "dbs", "--params", small_params,
                    "--scheduler", cluster.scheduler_address)
    assert r.returncode == 0, r.stderr
    assert [a["status"] for a in lines(r)] == ["ok"] and (tmp_path / "dbs" / "bar.h5").is_file()


def test_catalogue_input_errors(catalogue, dualarm, tmp_path):
    gone = dualarm("build-db", "--catalogue", catalogue, "--out", tmp_path / "x", "--scheduler", "tcp://127.0.0.1:9")
    assert gone.returncode == 2 and "tcp://127.0.0.1:9" in gone.stderr and "Traceback" not in gone.stderr
    assert not (tmp_path / "x").exists()                # nothing half-made: the folder waits for the cluster
    empty = tmp_path / "empty"
    empty.mkdir()
    r = dualarm("build-db", "--catalogue", empty, "--out", tmp_path / "y")
    assert r.returncode == 2 and "no mesh files" in r.stderr
    twins = tmp_path / "twins.txt"
    twins.write_text(f"{ROOT / 'objects' / 'bar.stl'}\n{ROOT / 'objects' / 'fixtures' / 'tray.stl'}\n"
                     f"{ROOT / 'objects' / 'bar.stl'}\n")
    r = dualarm("build-db", "--catalogue", twins, "--out", tmp_path / "z")
    assert r.returncode == 2 and "bar.h5" in r.stderr
    r = dualarm("build-db", "--object", OBJECTS / "bar.stl", "--out", tmp_path / "b.h5",
                "--scheduler", "tcp://127.0.0.1:9")
    assert r.returncode == 2 and "--catalogue" in r.stderr

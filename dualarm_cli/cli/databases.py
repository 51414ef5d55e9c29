"""The offline commands: ``build-db`` (an object, an environment or a catalogue) and ``inspect``."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from ..errors import InputError
from .common import PATH, SEED, Progress, check_workers, echo_json, note


@click.command("build-db")
@click.option("--object", "object_mesh", type=PATH, metavar="MESH",
              help="Object mesh (STL, OBJ, PLY, OFF, GLB, DAE): build an object database for --robot.")
@click.option("--environment", "env_mesh", type=PATH, metavar="MESH",
              help="Environment (fixture) mesh: build an environment database of its planar clusters.")
@click.option("--catalogue", type=PATH, metavar="DIR_OR_LIST",
              help="Build one object database per mesh of a folder (or of a list file, one path a line) into "
                   "--out DIR as DIR/<mesh stem>.h5, on Dask; unchanged databases are kept.")
@click.option("--robot", default=None, metavar="ROBOT",
              help="Robot name in robots/ or path to a robot TOML (object databases only)  [default: baxter]")
@click.option("--out", required=True, type=PATH, metavar="DB.h5|DIR",
              help="Database file to write (atomically); with --catalogue, the folder of the databases.")
@click.option("--scale", default=1.0, show_default=True, type=float,
              help="Multiply vertex coordinates by this (e.g. 0.001 for a mesh in millimetres).")
@click.option("--mass", default=None, type=float, metavar="KG",
              help="Object mass in kg  [default: volume x 2700 kg/m^3, aluminium]")
@click.option("--seed", default=0, show_default=True, type=SEED, help="Seed of every random choice of the build.")
@click.option("--workers", default=0, show_default=True, type=int,
              help="Worker processes for the IK of the build (0: one per core); with --catalogue, the local "
                   "cluster's worker processes, one mesh at a time each.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="With --catalogue: build on the Dask cluster of this scheduler (tcp://host:port) instead of a "
                   "local cluster; its workers must see the same paths.")
@click.option("--params", "params_file", type=PATH, metavar="PARAMS.toml", default=None,
              help="Build parameters to change: tables [cluster], [mesh], [grasp], [regrasp] "
                   "(see docs/database.md); the rest keep their defaults.")
def build_db(object_mesh, env_mesh, catalogue, robot, out, scale, mass, seed, workers, scheduler, params_file) -> None:
    """Build an object or an environment database (HDF5), or the object databases of a catalogue.

    \b
    dualarm build-db --object objects/bar.stl --out databases/bar.h5
    dualarm build-db --environment objects/fixtures/tray.stl --out databases/tray.h5
    dualarm build-db --catalogue objects --robot baxter --out databases/catalogue
    """
    from ..io.files import check_readable_file, check_writable

    if sum(x is not None for x in (object_mesh, env_mesh, catalogue)) != 1:
        raise InputError("build-db: give exactly one of --object MESH, --environment MESH or --catalogue DIR_OR_LIST")
    if env_mesh is not None and (robot is not None or mass is not None):
        raise InputError("build-db: --robot and --mass apply to object databases only; drop them with --environment")
    if scheduler is not None and catalogue is None:
        raise InputError("build-db: --scheduler applies to --catalogue builds only; drop it")
    workers = check_workers(workers)
    if catalogue is not None:
        if scheduler is not None and workers:
            raise InputError("build-db: --workers sizes the local cluster; the cluster of --scheduler has its own "
                             "workers, so drop one of them")
        sys.exit(_build_catalogue(catalogue, robot or "baxter", out, scale, mass, seed, workers, scheduler,
                                  params_file))
    check_writable(out)
    check_readable_file(object_mesh or env_mesh, "--object" if object_mesh is not None else "--environment")
    from ..builder import load_build_params   # after the paths are checked: a bad one is refused at once
    from ..catalogue import build_object_file

    params = load_build_params(params_file, seed=seed, workers=workers)
    if object_mesh is None:
        summary, notes = _build_environment(env_mesh, out, scale, params)
    else:
        progress = Progress()
        try:
            summary, notes = build_object_file(object_mesh, out, robot or "baxter", scale, mass, params, progress)
        finally:
            progress.close()
    note(notes)
    echo_json(summary)


def _build_environment(env_mesh, out, scale, params) -> tuple[dict, list[str]]:
    """Build and write the environment database of one mesh; its summary and notes (as build_object_file's)."""
    from ..builder import build_environment_database
    from ..db.hdf5 import write_database
    from ..io.meshes import load_mesh

    started = time.perf_counter()
    mesh = load_mesh(env_mesh, scale, "--environment", max_extent=params.mesh.max_environment_extent,
                     params=params.mesh)
    db = build_environment_database(mesh, params)
    path = write_database(out, db)
    summary = {"status": "ok", "out": str(path), "kind": db.kind, "faces": int(len(db.mesh.faces)),
               "clusters": db.clusters.count, "contacting": int(db.clusters.contacting.sum()),
               "seconds": round(time.perf_counter() - started, 3)}
    return summary, list(mesh.source.notes)


def _build_catalogue(catalogue, robot, out, scale, mass, seed, workers, scheduler, params_file) -> int:
    """A catalogue build, one JSON line a mesh; exit 2 if a mesh failed."""
    from ..builder import load_build_params
    from ..catalogue import build_catalogue, catalogue_meshes
    from ..io.robotfile import load_robot_spec

    meshes = catalogue_meshes(catalogue)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file; with --catalogue give a folder for the databases")
    if not out.parent.is_dir():
        raise InputError(f"--out {out}: folder {out.parent} does not exist; create it or choose another path")
    if mass is not None and not (mass > 0 and mass < float("inf")):
        raise InputError(f"--mass {mass}: must be a positive number of kilograms")
    params = load_build_params(params_file, seed=seed)
    spec = load_robot_spec(robot)  # checked here, named by its resolved path for the workers
    progress = Progress()
    failed = []
    try:
        for answer in build_catalogue(meshes, out.resolve(), str(spec.path), scale, mass, params, scheduler,
                                      workers, progress):
            progress.close()
            if answer["status"] == "error":
                failed.append(Path(answer["mesh"]).name)
            note(f"{Path(answer['mesh']).name}: {n}" for n in answer.pop("notes", []))
            echo_json(answer)
    finally:
        progress.close()
    if failed:
        click.echo(f"Error: {len(failed)} of {len(meshes)} meshes failed ({', '.join(failed)}); their lines on "
                   "stdout give each error", err=True)
    return 2 if failed else 0


@click.command("inspect")
@click.argument("database", type=PATH)
@click.option("--json", "as_json", is_flag=True, help="Print the attributes and counts as one JSON object.")
def inspect_db(database, as_json) -> None:
    """Summarise a database: kind, counts, parameters and what it was built from.

    \b
    dualarm inspect databases/bar.h5
    """
    from ..db.hdf5 import read_database
    from ..db.summary import summarise

    summary = summarise(read_database(database, kind=None))
    click.echo(json.dumps(summary.as_dict()) if as_json else summary.text())

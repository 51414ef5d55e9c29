"""Object databases for a catalogue of parts, one per mesh, built on Dask distributed (docs/contract.md,
"Catalogue builds").

:func:`build_object_file` is what ``build-db --object`` does (load, build, write
atomically), so a catalogue's database is byte-identical to the single build's. The unit of
work is one mesh's database, independent of every other: :func:`build_catalogue` submits one
task a mesh to a Dask cluster (a ``LocalCluster`` on 127.0.0.1 with one single-threaded
worker process per core, no dashboard; or an existing scheduler by address), skips the
databases whose mesh, robot description and parameters are unchanged (:func:`is_current`,
by their recorded hashes and parameters), and reports a failing mesh without stopping the
others. Workers of a real cluster must see the same paths (a shared filesystem).
"""

from __future__ import annotations

import logging
import os
import re
import socket
import struct
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable, Iterator

from .errors import DualarmError, InputError

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".glb", ".gltf", ".dae")


def catalogue_meshes(source: Path | str) -> list[Path]:
    """The meshes of a catalogue: the mesh files of a folder (by name), or a list file of paths, one a line
    (relative to the list; blank lines and ``#`` comments skipped). Absolute paths, in order."""
    source = Path(source)
    if source.is_dir():
        meshes = sorted(p for p in source.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
        if not meshes:
            raise InputError(f"--catalogue {source}: no mesh files ({', '.join(MESH_SUFFIXES)}) in this folder")
    elif source.is_file():
        try:
            lines = source.read_text(encoding="utf-8").splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"--catalogue {source}: cannot be read as a list of mesh paths ({exc})") from None
        meshes = [source.parent / line.strip() for line in lines if line.strip() and not line.strip().startswith("#")]
        if not meshes:
            raise InputError(f"--catalogue {source}: lists no mesh; give one mesh path a line")
    else:
        raise InputError(f"--catalogue {source}: no such folder or list file; check the path")
    meshes = [Path(os.path.abspath(m)) for m in meshes]   # links not followed: a broken one is that mesh's error
    stems: dict[str, Path] = {}
    for mesh in meshes:
        if mesh.stem in stems:
            raise InputError(f"--catalogue {source}: {stems[mesh.stem]} and {mesh} would both be written to "
                             f"{mesh.stem}.h5; rename one")
        stems[mesh.stem] = mesh
    return meshes


def database_path(out_dir: Path, mesh: Path) -> Path:
    """Where the catalogue writes the database of ``mesh``: ``out_dir/<mesh stem>.h5``."""
    return Path(out_dir) / f"{Path(mesh).stem}.h5"


def build_object_file(mesh_path: Path | str, out: Path | str, robot: str, scale: float = 1.0,
                      mass: float | None = None, params=None, progress=None) -> tuple[dict, list[str]]:
    """Build the object database of one mesh for ``robot`` (name or path) and write it to ``out`` atomically.

    Returns the summary the command prints (counts, seconds) and the notes for the user.
    ``params`` are :class:`~dualarm_cli.builder.BuildParams` (default: the defaults).
    """
    from .builder import BuildParams, build_object_database, grasp_notes
    from .db.hdf5 import write_database
    from .db.summary import grasp_counts
    from .io.meshes import load_mesh
    from .io.robotfile import load_robot_spec

    started = time.perf_counter()
    params = BuildParams() if params is None else params
    spec = load_robot_spec(robot)
    mesh = load_mesh(Path(mesh_path), scale, "--object", params=params.mesh, solid=True)
    db = build_object_database(mesh, spec, mass, params, progress)
    path = write_database(out, db)
    summary = {"status": "ok", "out": str(path), "kind": db.kind, "faces": int(len(db.mesh.faces)),
               "clusters": db.clusters.count, "contacting": int(db.clusters.contacting.sum()), **grasp_counts(db),
               "seconds": round(time.perf_counter() - started, 3)}
    return summary, [*mesh.source.notes, *grasp_notes(db, spec)]


def is_current(db_path: Path, mesh_path: Path, robot: str, scale: float, mass: float | None, params) -> bool:
    """Whether ``db_path`` holds the database :func:`build_object_file` would write: the same schema, mesh file
    (SHA-256, path, scale), robot description (SHA-256), mass and every build parameter. False if it is missing,
    unreadable, or the mesh does not load (the build then reports why)."""
    import h5py

    from .builder import object_attrs
    from .db import schema
    from .db.hdf5 import plain_attrs
    from .io.meshes import load_mesh
    from .io.robotfile import load_robot_spec

    if not Path(db_path).is_file():
        return False
    try:
        mesh = load_mesh(Path(mesh_path), scale, "--object", params=params.mesh, solid=True)
        expected = plain_attrs(object_attrs(mesh, load_robot_spec(robot), mass is not None, params))
        with h5py.File(db_path, "r") as f:
            stored = plain_attrs(f.attrs)
            stored_mass = float(f["/mesh"].attrs["mass"])
    except (DualarmError, OSError, KeyError, ValueError):
        return False
    return (stored.get("schema_version") == schema.SCHEMA_VERSION and schema.DIGEST_ATTR in stored
            and all(stored.get(k) == v for k, v in expected.items())
            and (mass is None or stored_mass == float(mass)))


def _build_task(mesh: str, out: str, robot: str, scale: float, mass: float | None, params) -> dict:
    """One Dask task: the answer of one mesh, its IK in the worker's own process (no pool inside a worker).

    A bad input is an answer (``status`` ``error``), not a failed task; a bug fails the task.
    """
    try:
        summary, notes = build_object_file(mesh, out, robot, scale, mass, replace(params, workers=1))
    except DualarmError as exc:
        return {"mesh": mesh, "status": "error", "error": str(exc)}
    return {"mesh": mesh, **summary, "notes": notes}


# what a catalogue task imports: loaded once in the local cluster's fork server, so no worker imports it again
BUILD_MODULES = ("distributed", "dualarm_cli.catalogue", "dualarm_cli.builder", "dualarm_cli.db.hdf5",
                 "dualarm_cli.io.meshes", "pinocchio")


def connect(scheduler: str | None, workers: int):
    """A Dask ``Client``: of the scheduler at ``scheduler`` (InputError naming it if unreachable), or of a new
    ``LocalCluster`` on 127.0.0.1 with ``workers`` single-threaded processes (0: one per core), no dashboard.

    The local workers are forked from a fork server that has imported :data:`BUILD_MODULES`
    (where the platform has one), rather than each starting a fresh interpreter that imports
    Dask and then the builder: about 2 s of CPU less per worker before its first task.
    """
    import multiprocessing

    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        address = probe_scheduler(scheduler)
        try:
            return Client(address, timeout="5s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot be reached ({exc}); {_START_ONE}") from None
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    with dask.config.set({"distributed.worker.multiprocessing-method": method}):
        if method == "forkserver":
            from distributed.utils import get_mp_context

            get_mp_context().set_forkserver_preload(list(BUILD_MODULES))   # after Dask's own (it sets it once)
        # no dashboard: Dask's HTTP routes off, on a free loopback port rather than 8787, and stopped once up
        with dask.config.set({"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}):
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    client = Client(cluster, set_as_default=False)
    client.run_on_scheduler(_stop_http)
    client.run(_stop_http)
    return client


def _stop_http(dask_scheduler=None, dask_worker=None) -> None:
    """Close the HTTP server a Dask scheduler or worker always starts (no HTTP port stays open)."""
    server = (dask_scheduler or dask_worker).http_server
    server.stop()


_START_ONE = ("start one with `dask scheduler` (and workers with `dask worker ADDRESS`) or drop --scheduler "
              "for a local cluster")
_ADDRESS = re.compile(r"^(?:tcp://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})$")


def probe_scheduler(scheduler: str, timeout: float = 5.0) -> str:
    """``tcp://HOST:PORT`` of ``scheduler`` if a Dask scheduler answers there, else an InputError naming it.

    Only TCP is supported (tls:// needs certificates, ucx:// a UCX build; both refused). A Dask
    scheduler writes its handshake as soon as it accepts a connection, its first 8 bytes the
    message's length: a peer that is silent for ``timeout`` seconds (an HTTP server waits for a
    request) or whose first bytes are no such length is not one, and is named before Dask reads it.
    """
    scheme = scheduler.split("://", 1)[0] if "://" in scheduler else "tcp"
    if scheme != "tcp":
        raise InputError(f"--scheduler {scheduler}: {scheme}:// is not supported (only tcp://HOST:PORT); "
                         "run the scheduler on TCP, e.g. `dask scheduler --protocol tcp`")
    match = _ADDRESS.match(scheduler)
    if not match or not 0 < int(match["port"]) < 65536:
        raise InputError(f"--scheduler {scheduler}: not an address; give tcp://HOST:PORT (a port 1-65535), as "
                         "`dask scheduler` prints it")
    host, port = match["host"].strip("[]"), int(match["port"])
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            head = b""
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    break
                head += chunk
    except TimeoutError:
        raise InputError(f"--scheduler {scheduler}: connected, but no Dask handshake came within {timeout:g} s; "
                         f"is it a Dask scheduler? {_START_ONE}") from None
    except OSError as exc:
        raise InputError(f"--scheduler {scheduler}: cannot be reached ({exc.strerror or exc}); {_START_ONE}") from None
    if len(head) < 8 or not 0 < struct.unpack("<Q", head)[0] < 2**20:
        raise InputError(f"--scheduler {scheduler}: answered {head!r}, not a Dask handshake; is it a Dask "
                         f"scheduler? {_START_ONE}")
    return f"tcp://{match['host']}:{port}"


def build_catalogue(meshes: list[Path], out_dir: Path, robot: str, scale: float = 1.0, mass: float | None = None,
                    params=None, scheduler: str | None = None, workers: int = 0,
                    progress: Callable[[str, int, int], None] | None = None) -> Iterator[dict]:
    """One answer a mesh, in the catalogue's order: ``{"mesh", "status": "ok" | "kept" | "error", ...}``.

    ``ok`` carries the build's summary and ``notes``, ``kept`` the database left as it was
    (unchanged inputs), ``error`` the mesh's error; the other meshes are built regardless.
    ``progress(stage, done, total)`` is told of every finished mesh. ``out_dir`` is created
    once the cluster is reached (an unreachable scheduler leaves no folder behind).
    """
    from .builder import BuildParams

    params = BuildParams() if params is None else params
    todo, answers = [], {}
    for mesh in meshes:
        out = database_path(out_dir, mesh)
        problem = _unreadable(mesh)
        if problem:
            answers[mesh] = {"mesh": str(mesh), "status": "error", "error": problem}
        elif is_current(out, mesh, robot, scale, mass, params):
            answers[mesh] = {"mesh": str(mesh), "status": "kept", "out": str(out.resolve())}
        else:
            todo.append((mesh, out))
    if todo:
        client = connect(scheduler, workers)
        try:
            Path(out_dir).mkdir(exist_ok=True)
            with client.as_current():
                answers.update(_run(client, todo, robot, scale, mass, params, progress))
        finally:
            cluster = client.cluster
            client.close()
            if cluster is not None:
                cluster.close()
    for mesh in meshes:
        yield answers[mesh]


def _unreadable(mesh: Path) -> str | None:
    """Why ``mesh`` cannot be read (missing, not a regular file...), or None: such a mesh is not submitted."""
    from .io.files import check_readable_file

    try:
        check_readable_file(mesh, "--catalogue mesh")
    except InputError as exc:
        return str(exc)
    return None


def _run(client, todo: list[tuple[Path, Path]], robot, scale, mass, params, progress) -> dict:
    """Submit one task a mesh, the largest mesh files first (the longest builds, so that no long one starts last
    while the other workers idle), and collect the answers as they finish."""
    from dask.distributed import as_completed

    size = {mesh: mesh.stat().st_size for mesh, _ in todo}
    futures = {client.submit(_build_task, str(mesh), str(out), robot, scale, mass, params, pure=False,
                             priority=size[mesh]): mesh
               for mesh, out in sorted(todo, key=lambda job: -size[job[0]])}
    answers = {}
    for done, future in enumerate(as_completed(futures), 1):
        mesh = futures[future]
        error = future.exception()
        answers[mesh] = future.result() if error is None else \
            {"mesh": str(mesh), "status": "error", "error": f"internal error ({type(error).__name__}: {error})"}
        if progress:
            progress("catalogue", done, len(todo))
    return answers

"""The ``dualarm`` command line: parse, call one library function, print. Nothing else."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import click

from . import __version__
from .errors import DualarmError, InputError, NoSolution

_PATH = click.Path(path_type=Path, dir_okay=True)
_scene_option = click.option("--scene", "scene_file", required=True, type=_PATH, metavar="SCENE.toml",
                             help="Scene file: the robot and the fixtures.")


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="dualarm")
def cli() -> None:
    """Dual-arm manipulation planning after K. Harada: stable placements, grasps, handovers, regrasps.

    Offline, `build-db` turns a mesh into a database; online commands answer from it.
    Exit codes: 0 answer on stdout, 1 no solution (JSON with "status": "no_plan"), 2 bad input.
    """


def _note(lines) -> None:
    for line in lines:
        click.echo(f"Note: {line}", err=True)


class _Progress:
    """``progress(stage, done, total)`` for the builders: one rewritten line on stderr, only on a terminal."""

    def __init__(self) -> None:
        self.enabled = sys.stderr.isatty()
        self.shown = False

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        width = 30
        filled = int(width * done / max(total, 1))
        click.echo(f"\r{stage:<26} [{'#' * filled}{'-' * (width - filled)}] {done}/{total}  ", err=True, nl=False)
        self.shown = True

    def close(self) -> None:
        if self.shown:
            click.echo("\r" + " " * 72 + "\r", err=True, nl=False)


@cli.command("build-db")
@click.option("--object", "object_mesh", type=_PATH, metavar="MESH",
              help="Object mesh (STL, OBJ, PLY, OFF, GLB, DAE): build an object database for --robot.")
@click.option("--environment", "env_mesh", type=_PATH, metavar="MESH",
              help="Environment (fixture) mesh: build an environment database of its planar clusters.")
@click.option("--catalogue", type=_PATH, metavar="DIR_OR_LIST",
              help="Build one object database per mesh of a folder (or of a list file, one path a line) into "
                   "--out DIR as DIR/<mesh stem>.h5, on Dask; unchanged databases are kept.")
@click.option("--robot", default=None, metavar="ROBOT",
              help="Robot name in robots/ or path to a robot TOML (object databases only)  [default: baxter]")
@click.option("--out", required=True, type=_PATH, metavar="DB.h5|DIR",
              help="Database file to write (atomically); with --catalogue, the folder of the databases.")
@click.option("--scale", default=1.0, show_default=True, type=float,
              help="Multiply vertex coordinates by this (e.g. 0.001 for a mesh in millimetres).")
@click.option("--mass", default=None, type=float, metavar="KG",
              help="Object mass in kg  [default: volume x 2700 kg/m^3, aluminium]")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of every random choice of the build.")
@click.option("--workers", default=0, show_default=True, type=int,
              help="Worker processes for the IK of the build (0: one per core); with --catalogue, the local "
                   "cluster's worker processes, one mesh at a time each.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="With --catalogue: build on the Dask cluster of this scheduler (tcp://host:port) instead of a "
                   "local cluster; its workers must see the same paths.")
@click.option("--params", "params_file", type=_PATH, metavar="PARAMS.toml", default=None,
              help="Build parameters to change: tables [cluster], [mesh], [grasp], [regrasp] "
                   "(see docs/database.md); the rest keep their defaults.")
def build_db(object_mesh, env_mesh, catalogue, robot, out, scale, mass, seed, workers, scheduler, params_file) -> None:
    """Build an object or an environment database (HDF5), or the object databases of a catalogue.

    \b
    dualarm build-db --object objects/bar.stl --out databases/bar.h5
    dualarm build-db --environment objects/fixtures/tray.stl --out databases/tray.h5
    dualarm build-db --catalogue objects --robot baxter --out databases/catalogue
    """
    from .builder import build_environment_database, load_build_params
    from .catalogue import build_object_file
    from .db.hdf5 import write_database
    from .io.files import check_writable
    from .io.meshes import load_mesh

    if sum(x is not None for x in (object_mesh, env_mesh, catalogue)) != 1:
        raise InputError("build-db: give exactly one of --object MESH, --environment MESH or --catalogue DIR_OR_LIST")
    if env_mesh is not None and (robot is not None or mass is not None):
        raise InputError("build-db: --robot and --mass apply to object databases only; drop them with --environment")
    if scheduler is not None and catalogue is None:
        raise InputError("build-db: --scheduler applies to --catalogue builds only; drop it")
    if workers < 0:
        raise InputError(f"--workers {workers}: must be 0 (one per core) or a positive number")
    if catalogue is not None:
        if scheduler is not None and workers:
            raise InputError("build-db: --workers sizes the local cluster; the cluster of --scheduler has its own "
                             "workers, so drop one of them")
        sys.exit(_build_catalogue(catalogue, robot or "baxter", out, scale, mass, seed, workers, scheduler,
                                  params_file))
    check_writable(out)
    params = load_build_params(params_file, seed=seed, workers=workers)
    started = time.perf_counter()
    if object_mesh is not None:
        progress = _Progress()
        try:
            summary, notes = build_object_file(object_mesh, out, robot or "baxter", scale, mass, params, progress)
        finally:
            progress.close()
        _note(notes)
        click.echo(json.dumps(summary))
        return
    mesh = load_mesh(env_mesh, scale, "--environment", max_extent=params.mesh.max_environment_extent,
                     params=params.mesh)
    db = build_environment_database(mesh, params)
    _note(mesh.source.notes)
    path = write_database(out, db)
    summary = {"status": "ok", "out": str(path), "kind": db.kind, "faces": int(len(db.mesh.faces)),
               "clusters": db.clusters.count, "contacting": int(db.clusters.contacting.sum()),
               "seconds": round(time.perf_counter() - started, 3)}
    click.echo(json.dumps(summary))


def _build_catalogue(catalogue, robot, out, scale, mass, seed, workers, scheduler, params_file) -> int:
    """A catalogue build, one JSON line a mesh; exit 2 if a mesh failed."""
    from .builder import load_build_params
    from .catalogue import build_catalogue, catalogue_meshes
    from .io.robotfile import load_robot_spec

    meshes = catalogue_meshes(catalogue)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file; with --catalogue give a folder for the databases")
    if not out.parent.is_dir():
        raise InputError(f"--out {out}: folder {out.parent} does not exist; create it or choose another path")
    if mass is not None and not (mass > 0 and mass < float("inf")):
        raise InputError(f"--mass {mass}: must be a positive number of kilograms")
    params = load_build_params(params_file, seed=seed)
    spec = load_robot_spec(robot)  # checked here, named by its resolved path for the workers
    progress = _Progress()
    failed = []
    try:
        for answer in build_catalogue(meshes, out.resolve(), str(spec.path), scale, mass, params, scheduler,
                                      workers, progress):
            progress.close()
            if answer["status"] == "error":
                failed.append(Path(answer["mesh"]).name)
            _note(f"{Path(answer['mesh']).name}: {n}" for n in answer.pop("notes", []))
            click.echo(json.dumps(answer))
    finally:
        progress.close()
    if failed:
        click.echo(f"Error: {len(failed)} of {len(meshes)} meshes failed ({', '.join(failed)}); their lines on "
                   "stdout give each error", err=True)
    return 2 if failed else 0


@cli.command("inspect")
@click.argument("database", type=_PATH)
@click.option("--json", "as_json", is_flag=True, help="Print the attributes and counts as one JSON object.")
def inspect_db(database, as_json) -> None:
    """Summarise a database: kind, counts, parameters and what it was built from.

    \b
    dualarm inspect databases/bar.h5
    """
    from .db.hdf5 import read_database
    from .db.summary import summarise

    summary = summarise(read_database(database, kind=None))
    click.echo(json.dumps(summary.as_dict()) if as_json else summary.text())


@cli.command("plan-place")
@click.option("--object-db", required=True, type=_PATH, metavar="DB.h5", help="Object database (from build-db --object).")
@click.option("--env-db", required=True, type=_PATH, metavar="ENV.h5",
              help="Environment database (from build-db --environment).")
@click.option("--point", required=True, metavar="X,Y,Z",
              help="Where to put the object, in the environment mesh's frame (m).")
@click.option("--env-pose", default=None, metavar="POSE",
              help="Pose of the environment in the world: pose JSON or x,y,z,qx,qy,qz,qw  [default: identity]")
@click.option("--top", default=5, show_default=True, type=int, help="How many placements to print, nearest first.")
@click.option("--radius", default=0.1, show_default=True, type=float,
              help="Use environment clusters within this distance (m) of the point.")
@click.option("--friction", default=None, type=float, metavar="MU",
              help="Coulomb friction coefficient at the contacts  [default: 0.5]")
@click.option("--sink-allowance", default=None, type=float, metavar="M",
              help="How deep (m) a resting object may sink into its support  [default: 0.002]")
@click.option("--band", default=None, type=float, metavar="M",
              help="The touching set: points within this (m) of the object's smallest gap  [default: 0.0002]")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the positions sampled around the point.")
@click.option("--keep-symmetric", is_flag=True,
              help="List poses that differ only by a symmetry of the part (by default they count as one).")
@click.option("--verbose", is_flag=True, help="Print how many candidates each test pruned to stderr.")
def plan_place_cmd(object_db, env_db, point, env_pose, top, radius, friction, sink_allowance, band, seed,
                   keep_symmetric, verbose) -> None:
    """Stable poses of the object resting on the environment near a point (JSON Lines, nearest first).

    \b
    dualarm plan-place --object-db databases/bar.h5 --env-db databases/tray.h5 --point 0,0,0.01
    """
    from dataclasses import replace

    import numpy as np

    from .db.hdf5 import read_database
    from .params import PlaceParams
    from .placement.planner import plan_place
    from .poses import parse_point, parse_pose, pose_to_json

    given = {"friction": friction, "sink_allowance": sink_allowance, "band": band}
    contact = replace(PlaceParams().contact, **{k: v for k, v in given.items() if v is not None})
    params = replace(PlaceParams(), merge_symmetric=not keep_symmetric, contact=contact)
    T_world_env = np.eye(4) if env_pose is None else parse_pose(env_pose, "--env-pose")
    result = plan_place(read_database(object_db, "object"), read_database(env_db, "environment"), T_world_env,
                        parse_point(point, "--point"), top=top, radius=radius, params=params, seed=seed)
    for p in result.placements:
        click.echo(json.dumps({"pose": pose_to_json(p.T_world_object), "distance": round(p.distance, 6),
                               "object_cluster": p.object_cluster, "env_cluster": p.env_cluster,
                               "contact_points": np.round(p.contact_points, 6).tolist(),
                               "stability_margin": round(p.stability_margin, 6),
                               "robustness": round(p.robustness, 6), "contact_params": contact.as_json()}))
    if verbose:
        click.echo("Counts: " + ", ".join(f"{k} {v}" for k, v in result.counts._asdict().items()), err=True)


@cli.command("plan-pickplace")
@click.option("--object-db", required=True, type=_PATH, metavar="DB.h5", help="Object database (from build-db --object).")
@_scene_option
@click.option("--start", default=None, metavar="POSE",
              help="Where the object lies (T_world_object): pose JSON or x,y,z,qx,qy,qz,qw.")
@click.option("--goal", "goal_args", multiple=True, metavar="POSE|-",
              help="Where to place it: a pose, or - to read every JSON line of stdin (each line's \"pose\", as "
                   "plan-place prints them). Repeat for more candidates: they are tried in order, the first "
                   "feasible one is planned to and the plan gives its index as \"goal_index\".")
@click.option("--queries", "queries_file", default=None, type=_PATH, metavar="FILE|-",
              help="Answer many queries with one set-up: JSON Lines {\"id\", \"start\", \"goal\" (pose or list), "
                   "\"strategy\", \"mass\"}, one answer a line in input order (instead of --start/--goal).")
@click.option("--strategy", default="auto", show_default=True, metavar="auto|SEQUENCE",
              help="auto: the manipulation graph's cheapest plan; right, left, both: one arm or both hands, no grasp "
                   "change; or grasp changes in order joined by + (handover, place-regrasp, both-place-regrasp, join, "
                   "leave), e.g. handover+place-regrasp, to force them.")
@click.option("--max-grasp-changes", default=3, show_default=True, type=int, metavar="N",
              help="At most this many grasp changes in an auto plan.")
@click.option("--mass", default=None, type=float, metavar="KG",
              help="The object's mass for the payload decision (default: the database's); above the robot's "
                   "payload_kg per arm only two-handed plans count.")
@click.option("--initial-q", default=None, metavar="JSON",
              help='Where the robot starts: JSON object of joint values by name (rad), e.g. {"right_s0": 0.3}; '
                   "joints not named are at the robot description's home  [default: home]")
@click.option("--postures-only", is_flag=True,
              help="Plan the key postures only, without the motion between them (faster; no \"motion\" field).")
@click.option("--workers", default=0, show_default=True, type=int,
              help="IK worker processes (0: one per core); with --queries, processes that answer queries side by "
                   "side, each solving its own IK. Answers do not depend on it.")
@click.option("--seed", default=0, show_default=True, type=int,
              help="Seed of the IK restarts, table placements and OMPL's motion planner.")
@click.option("--pretty", is_flag=True, help="Indent the JSON plan (not with --queries: one answer a line).")
def plan_pickplace_cmd(object_db, scene_file, start, goal_args, queries_file, strategy, max_grasp_changes, mass,
                       initial_q, postures_only, workers, seed, pretty) -> None:
    """Postures that pick the object at --start and place it at --goal (the manipulation graph).

    \b
    dualarm plan-place --object-db databases/l_bracket.h5 --env-db databases/tray_env.h5 \\
        --env-pose 0.65,0.65,-0.18,0,0,0,1 --point 0,0,0.01 --top 3 \\
    | dualarm plan-pickplace --object-db databases/l_bracket.h5 --scene scenes/demo.toml \\
        --start 0.7,-0.7,-0.1499,0,0,0,1 --goal -
    dualarm plan-pickplace --object-db databases/l_bracket.h5 --scene scenes/demo.toml --queries queries.jsonl
    """
    from .params import GraphParams
    from .planning.goals import goal_from_json, goals_from_lines
    from .planning.pickplace import check_query, plan_pickplace
    from .poses import parse_pose

    graph_params = GraphParams(max_grasp_changes=max_grasp_changes)
    options = {"initial_q": None if initial_q is None else _joint_values(initial_q, "--initial-q"),
               "postures_only": postures_only}

    if workers < 0:
        raise InputError(f"--workers {workers}: must be 0 (one per core) or a positive number")
    if queries_file is not None:
        if start is not None or goal_args or pretty:
            raise InputError("plan-pickplace: --queries takes start and goal from its lines; drop --start, --goal "
                             "and --pretty")
        sys.exit(_answer_queries(object_db, scene_file, queries_file, strategy, mass, workers, seed, graph_params,
                                 options))
    if start is None or not goal_args:
        raise InputError("plan-pickplace: give --start POSE and --goal POSE|- (or --queries FILE|-)")
    if sum(g.strip() == "-" for g in goal_args) > 1:
        raise InputError("--goal - may be given once (stdin is read once); repeat --goal with poses for more")
    check_query(strategy, mass, max_grasp_changes)
    T_start = parse_pose(start, "--start")
    goals = []
    for text in goal_args:
        goals += goals_from_lines(sys.stdin) if text.strip() == "-" else [goal_from_json(text, "--goal")]
    plan = plan_pickplace(object_db, scene_file, T_start, goals, strategy, workers, seed, mass=mass,
                          graph_params=graph_params, initial_q=options["initial_q"],
                          postures_only=options["postures_only"])
    click.echo(json.dumps(plan.to_json(), indent=2 if pretty else None))


def _joint_values(text: str, flag: str) -> dict:
    """A JSON object of joint values by name, from the command line."""
    try:
        values = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{flag}: not JSON ({exc.msg}); give an object of joint values by name, "
                         'e.g. \'{"right_s0": 0.1}\'') from None
    if not isinstance(values, dict):
        raise InputError(f"{flag}: expected a JSON object of joint values by name, got {type(values).__name__}")
    return values


@cli.command("plan-motion")
@_scene_option
@click.option("--start-q", required=True, metavar="JSON",
              help="The start configuration: JSON object of joint values by name (rad); joints not named are at home.")
@click.option("--goal-q", required=True, metavar="JSON",
              help="The goal configuration: JSON object of joint values by name; joints not named keep the start's.")
@click.option("--arms", type=click.Choice(["right", "left", "both"]), default=None,
              help="The arms that may move  [default: those whose joints differ between start and goal]")
@click.option("--time-limit", default=5.0, show_default=True, type=float, metavar="S",
              help="Seconds OMPL may search for a path before the command gives up (exit 1).")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of OMPL's planner (same seed, same motion).")
@click.option("--pretty", is_flag=True, help="Indent the JSON answer.")
def plan_motion_cmd(scene_file, start_q, goal_q, arms, time_limit, seed, pretty) -> None:
    """A collision-free, timed motion between two whole configurations (OMPL, then TOPP-RA).

    \b
    dualarm plan-motion --scene scenes/demo.toml --start-q '{}' \\
        --goal-q '{"right_s0": -0.6, "right_s1": -0.3, "right_e1": 1.2}'
    """
    from .planning.motion_query import plan_motion

    answer = plan_motion(scene_file, _joint_values(start_q, "--start-q"), _joint_values(goal_q, "--goal-q"),
                         arms, time_limit, seed)
    click.echo(json.dumps(answer.to_json(), indent=2 if pretty else None))


def _answer_queries(object_db, scene_file, queries_file, strategy, mass, workers, seed, graph_params, options) -> int:
    """Run a --queries batch, one answer a line as it is found; the exit code: 2 a bad line, 1 a query without a plan."""
    from .planning.batch import answer_queries
    from .planning.pickplace import PickPlaceSession, check_query

    check_query(strategy, mass, graph_params.max_grasp_changes)
    if str(queries_file) == "-":
        lines = sys.stdin
    else:
        try:
            lines = open(queries_file, encoding="utf-8")
        except OSError as exc:
            raise InputError(f"--queries {queries_file}: cannot be read ({exc.strerror or exc})") from None
    statuses = set()
    processes = workers or os.cpu_count() or 1
    # queries side by side in forked processes, each with its own IK: no IK pool in the session
    with lines, PickPlaceSession(object_db, scene_file, 1 if processes > 1 else workers,
                                 graph_params=graph_params) as session:
        try:
            for answer in answer_queries(session, lines, strategy, mass, seed, processes, options=options):
                statuses.add(answer["status"])
                click.echo(json.dumps(answer))
        except UnicodeDecodeError:
            raise InputError(f"--queries {queries_file}: not UTF-8 text; give JSON Lines") from None
    return 2 if "error" in statuses else 1 if "no_plan" in statuses else 0


@cli.command("check")
@click.argument("plan_file", type=_PATH, metavar="PLAN.json")
@click.option("--scene", "scene_file", type=_PATH, metavar="SCENE.toml",
              help="Judge the plan against this scene's fixtures (and robot) instead of the ones the plan names; "
                   "a plan whose scene differs fails the claim 'scene'.")
@click.option("--initial-q", "initial_q", metavar="JSON",
              help="Joint values by name the motion must start from, when the plan does not record them "
                   "(default: the robot description's home).")
@click.option("--pretty", is_flag=True, help="Indent the JSON report.")
def check_cmd(plan_file, scene_file, initial_q, pretty) -> None:
    """Check a plan (or a plan-motion answer) against every claim of the contract, independently of the planner.

    Prints a JSON report; exit 0 when every claim holds, 1 when one fails (the report
    names the claim and the step or segment), 2 when the plan is malformed. PLAN.json may be - (stdin).

    \b
    dualarm plan-pickplace ... > plan.json && dualarm check plan.json --scene scenes/demo.toml
    """
    from .check import check_plan
    from .io.jsonfile import read_json_file

    initial = None if initial_q is None else _joint_values(initial_q, "--initial-q")
    document = read_json_file(plan_file, "plan file", "give the output of `dualarm plan-pickplace` or `plan-motion`")
    report = check_plan(document, scene_file, initial)
    click.echo(json.dumps(report.to_json(), indent=2 if pretty else None))
    if not report.ok:
        sys.exit(1)


@cli.command("show")
@click.argument("source", required=False, type=_PATH, metavar="[DB.h5|PLAN.json]")
@click.option("--out", type=_PATH, metavar="PNG", help="Picture to write (PNG).")
@click.option("--glb", type=_PATH, metavar="GLB", help="Also (or only) write the scene as a GLB file for any 3D viewer.")
@click.option("--width", default=1600, show_default=True, type=int, metavar="PX", help="Width of the picture in pixels.")
@click.option("--height", default=900, show_default=True, type=int, metavar="PX", help="Height of the picture in pixels.")
@click.option("--grasps", "grasp_hands", type=click.Choice(["right", "left", "both"]),
              help="Database form: draw the best grasps of this hand as gripper outlines (object databases).")
@click.option("--max-grasps", default=12, show_default=True, type=int,
              help="Database form: how many grasps of each hand to draw, best first.")
@click.option("--placements", type=_PATH, metavar="FILE.jsonl",
              help="Placements form: the JSON Lines output of `dualarm plan-place` (needs --object-db and --env-db).")
@click.option("--object-db", type=_PATH, metavar="DB.h5", help="Placements form: the object database the placements are of.")
@click.option("--env-db", type=_PATH, metavar="ENV.h5", help="Placements form: the environment database they rest on.")
@click.option("--env-pose", default=None, metavar="POSE",
              help="Placements form: pose of the environment in the world, as given to plan-place  [default: identity]")
@click.option("--top", default=4, show_default=True, type=int, help="Placements form: how many placements to draw, best first.")
@click.option("--robot-geometry", type=click.Choice(["collision", "visual"]), default=None,
              help="Plan form: draw the robot's collision shapes (fast) or its visual meshes  [default: collision]")
@click.option("--filmstrip", type=int, default=None, metavar="N",
              help="Plan form: draw N frames of the plan's motion, evenly spaced in time (first and last row "
                   "included), as panels of one --out PNG, each titled with its time and segment kind. "
                   "Needs a plan with a `motion`. (A --glb of a plan with a motion is always animated.)")
def show(source, out, glb, width, height, grasp_hands, max_grasps, placements, object_db, env_db, env_pose, top,
         robot_geometry, filmstrip) -> None:
    """Draw a database's clusters, placements or a plan's postures as a PNG (and a GLB).

    A plan with a `motion` (or a `dualarm plan-motion` output) gets an animated GLB: every
    robot link and the object move along the motion in any glTF viewer.

    \b
    dualarm show databases/bar.h5 --out clusters.png [--grasps right]
    dualarm show --placements placements.jsonl --object-db databases/bar.h5 --env-db databases/tray.h5 --out place.png
    dualarm show plan.json --out plan.png --glb plan.glb
    dualarm show plan.json --filmstrip 8 --out film.png
    """
    from .params import RenderParams

    params = RenderParams()
    started = time.perf_counter()
    if (source is None) == (placements is None):
        raise InputError("show: give one of a database (DB.h5), a plan (PLAN.json) or --placements FILE "
                         f"(with --object-db and --env-db){'' if source is None else ', not both'}")
    form = "placements" if placements is not None else "database" if _is_hdf5(source) else "plan"
    only = {"--grasps": ("database", grasp_hands), "--object-db": ("placements", object_db),
            "--env-db": ("placements", env_db), "--env-pose": ("placements", env_pose),
            "--robot-geometry": ("plan", robot_geometry), "--filmstrip": ("plan", filmstrip)}
    for flag, (applies_to, value) in only.items():
        if value is not None and form != applies_to:
            raise InputError(f"show: {flag} applies to the {applies_to} form only (this is the {form} form); drop it")
    if form == "placements" and (object_db is None or env_db is None):
        raise InputError("show: --placements needs both --object-db DB.h5 and --env-db ENV.h5")
    if out is None and glb is None:
        raise InputError("show: give --out PNG, --glb GLB or both")
    for name, value in (("--width", width), ("--height", height)):
        if not params.min_size_px <= value <= params.max_size_px:
            raise InputError(f"{name} {value}: must be between {params.min_size_px} and {params.max_size_px} pixels")
    for name, value in (("--top", top), ("--max-grasps", max_grasps)):
        if value < 1:
            raise InputError(f"{name} {value}: must be at least 1")
    if filmstrip is not None:
        if out is None:
            raise InputError("show: --filmstrip draws into a PNG; give --out FILM.png")
        if not 1 <= filmstrip <= params.max_filmstrip_frames:
            raise InputError(f"--filmstrip {filmstrip}: must be between 1 and {params.max_filmstrip_frames} frames")
    import numpy as np

    from .io.files import check_writable
    from .poses import parse_pose
    from .render import show as render

    png = check_writable(out, "--out") if out is not None else None
    glb_path = check_writable(glb, "--glb") if glb is not None else None
    glb_picture = None   # the GLB's picture where it is not the PNG's (a plan's animated motion)
    if form == "database":
        sides = {"both": ("right", "left"), None: ()}.get(grasp_hands, (grasp_hands,))
        picture = render.database_picture(source, sides, max_grasps, params)
    elif form == "placements":
        T_world_env = np.eye(4) if env_pose is None else parse_pose(env_pose, "--env-pose")
        picture = render.placements_picture(placements, object_db, env_db, T_world_env, top, params)
    else:
        plan = render.PlanFile(source, robot_geometry or "collision")
        picture = plan.filmstrip(filmstrip) if filmstrip is not None else plan.still() if png is not None else None
        glb_picture = plan.animated() if glb_path is not None else None
        picture = picture or glb_picture
    written = render.write_picture(picture, png, glb_path, width, height, params, glb_picture)
    click.echo(json.dumps({"status": "ok", **written, "seconds": round(time.perf_counter() - started, 3)}))


def _is_hdf5(path: Path) -> bool:
    """An HDF5 file by its name or its signature (a plan is JSON)."""
    if path.suffix.lower() in (".h5", ".hdf5"):
        return True
    try:
        with open(path, "rb") as fh:
            return fh.read(8) == b"\x89HDF\r\n\x1a\n"
    except OSError:
        return False


def main() -> None:
    """Console entry point: runs the CLI and maps errors to exit codes (1 no plan, 2 bad input)."""
    try:
        cli.main(standalone_mode=False)
    except NoSolution as exc:
        click.echo(json.dumps({"status": "no_plan", "reason": exc.reason}))
        click.echo(f"No plan: {exc.reason}", err=True)
        sys.exit(exc.exit_code)
    except DualarmError as exc:
        click.echo(f"Error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        click.echo("Error: interrupted; nothing was left half-written", err=True)
        sys.exit(130)
    except click.UsageError as exc:
        command = exc.ctx.command_path if exc.ctx else "dualarm"
        click.echo(f"Error: {exc.format_message()} (see `{command} --help`)", err=True)
        sys.exit(2)
    except click.ClickException as exc:
        click.echo(f"Error: {exc.format_message()}", err=True)
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except Exception as exc:  # a bug, not the user's input: say so, never pretend it is "no plan" (exit 1)
        if os.environ.get("DUALARM_DEBUG"):
            raise
        click.echo(f"Error: internal error ({type(exc).__name__}: {exc}); please report it, with the command "
                   "(DUALARM_DEBUG=1 shows the traceback)", err=True)
        sys.exit(3)

"""``plan-place``: stable placements of the object on an environment near a point, one JSON line each."""

from __future__ import annotations

import click

from .common import PATH, SEED, echo_json


@click.command("plan-place")
@click.option("--object-db", required=True, type=PATH, metavar="DB.h5", help="Object database (from build-db --object).")
@click.option("--env-db", required=True, type=PATH, metavar="ENV.h5",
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
@click.option("--seed", default=0, show_default=True, type=SEED, help="Seed of the positions sampled around the point.")
@click.option("--time-limit", default=10.0, show_default=True, type=float, metavar="S",
              help="Seconds the search may take; then the placements found so far, each marked \"complete\": "
                   "false, or exit 1 naming the stage when there is none.")
@click.option("--keep-symmetric", is_flag=True,
              help="List poses that differ only by a symmetry of the part (by default they count as one).")
@click.option("--verbose", is_flag=True, help="Print how many candidates each test pruned to stderr.")
def plan_place_cmd(object_db, env_db, point, env_pose, top, radius, friction, sink_allowance, band, seed,
                   time_limit, keep_symmetric, verbose) -> None:
    """Stable poses of the object resting on the environment near a point (JSON Lines, nearest first).

    \b
    dualarm plan-place --object-db databases/bar.h5 --env-db databases/tray.h5 --point 0,0,0.01
    """
    from dataclasses import replace

    import numpy as np

    from ..contract.placement import placement_to_json
    from ..contract.query import check_time_limit
    from ..db.hdf5 import read_database
    from ..params import PlaceParams
    from ..placement.planner import plan_place
    from ..poses import parse_point, parse_pose

    check_time_limit(time_limit)
    given = {"friction": friction, "sink_allowance": sink_allowance, "band": band}
    contact = replace(PlaceParams().contact, **{k: v for k, v in given.items() if v is not None})
    params = replace(PlaceParams(), merge_symmetric=not keep_symmetric, contact=contact)
    T_world_env = np.eye(4) if env_pose is None else parse_pose(env_pose, "--env-pose")
    result = plan_place(read_database(object_db, "object"), read_database(env_db, "environment"), T_world_env,
                        parse_point(point, "--point"), top=top, radius=radius, params=params, seed=seed,
                        time_limit=time_limit)
    for p in result.placements:
        echo_json({**placement_to_json(p, contact), **({} if result.complete else {"complete": False})})
    if verbose:
        click.echo("Counts: " + ", ".join(f"{k} {v}" for k, v in result.counts._asdict().items()), err=True)

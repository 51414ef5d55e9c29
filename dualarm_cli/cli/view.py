"""``view``: a plan or an object database as an interactive 3-D page in the browser, on viser (optional extra)."""

from __future__ import annotations

import importlib
import sys

import click

from ..errors import InputError
from .common import PATH, echo_json
from .show import _is_hdf5


@click.command("view")
@click.argument("source", type=PATH, metavar="PLAN.json|DB.h5")
@click.option("--scene", "scene_file", type=PATH, metavar="SCENE.toml",
              help="Plan: judge the clearances against this scene's fixtures (as `dualarm check --scene`); "
                   "database: draw this scene's robot and fixtures around the handover poses.")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Address the page is served on; only this machine can open it unless you give another "
                   "(0.0.0.0: every interface).")
@click.option("--port", default=8080, show_default=True, type=click.IntRange(0, 65535),
              help="Port of the page (the next free one when taken; 0: any free port).")
@click.option("--geometry", type=click.Choice(["collision", "visual"]), default="collision", show_default=True,
              help="The robot geometry drawn first (the page switches between them).")
@click.option("--record", type=PATH, metavar="OUT.viser",
              help="Plan: write the motion into a .viser file that viser's client replays without a server, "
                   "and exit instead of serving.")
def view_cmd(source, scene_file, host, port, geometry, record) -> None:
    """Open a plan or an object database as a 3-D page in the browser (viser); Ctrl-C ends it.

    A plan: the cell along the motion, a timeline with the steps marked, play/pause and
    speed, the segment's kind, moving arms and holding hands, the grasp frames, the
    clearance of the configuration shown and buttons to each class's closest approach
    (from `dualarm check`). An object database: clusters coloured by tag, each hand's
    grasps, the handover poses DP. Prints one JSON line with the page's address.

    \b
    dualarm view databases/demo_plan.json --scene scenes/demo.toml
    dualarm view databases/l_bracket.h5
    dualarm view databases/demo_plan.json --record plan.viser
    """
    try:
        importlib.import_module("viser")    # the optional extra: only this command needs it
    except ImportError:
        raise InputError("dualarm view needs viser, which is not installed; install the view extra: "
                         "pip install 'dualarm_cli[view]' (or `make install`)") from None
    from ..io.files import check_writable
    from ..io.meshes import check_readable_file

    source = check_readable_file(source, "PLAN.json|DB.h5")
    form = "database" if _is_hdf5(source) else "plan"
    if record is not None and form != "plan":
        raise InputError("--record records a plan's motion; give a PLAN.json (a database has no motion)")
    if record is None:
        _check_host(host)
    from ..view import record as record_motion
    from ..view import serve

    if record is not None:
        echo_json(record_motion(source, scene_file, check_writable(record, "--record"), geometry))
        return
    echo_json(serve(source, form, scene_file, host, port, geometry, _announce))


def _announce(line: dict) -> None:
    """The page's address: the JSON line on stdout (flushed: a script waits for it), a hint on stderr."""
    echo_json(line)
    sys.stdout.flush()
    click.echo(f"Open {line['url']} in a browser; Ctrl-C ends the server.", err=True)


def _check_host(host: str) -> None:
    """:class:`InputError` unless this machine can serve on ``host`` (viser would try port after port forever)."""
    import socket

    try:
        family = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)[0][0]
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.bind((host, 0))
    except (OSError, UnicodeError) as exc:
        raise InputError(f"--host {host}: this machine cannot serve on it ({exc}); give one of its addresses, "
                         "127.0.0.1 (this machine only) or 0.0.0.0 (every interface)") from None

"""The ``dualarm`` command line: each command parses its flags, calls one library function and prints the answer
through the contract's writers (docs/contract.md). ``main`` is the console script.

One module per command group: :mod:`.databases` (``build-db``, ``inspect``), :mod:`.place`
(``plan-place``), :mod:`.plan` (``plan-pickplace``, ``plan-motion``), :mod:`.check`
(``check``), :mod:`.show` (``show``), :mod:`.simulate` (``simulate``), :mod:`.view` (``view``); :mod:`.common` holds what they share.
"""

from __future__ import annotations

import json
import os
import sys

import click

from .. import __version__
from ..errors import DualarmError, NoSolution
from .check import check_cmd
from .databases import build_db, inspect_db
from .place import plan_place_cmd
from .plan import plan_motion_cmd, plan_pickplace_cmd
from .show import show
from .simulate import simulate_cmd
from .view import view_cmd


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="dualarm")
def cli() -> None:
    """Dual-arm manipulation planning after K. Harada: stable placements, grasps, handovers, regrasps.

    Offline, `build-db` turns a mesh into a database; online commands answer from it.
    Exit codes: 0 answer on stdout, 1 no solution (JSON with "status": "no_plan"), 2 bad input.
    """


for command in (build_db, inspect_db, plan_place_cmd, plan_pickplace_cmd, plan_motion_cmd, check_cmd, show,
                simulate_cmd, view_cmd):
    cli.add_command(command)


def main() -> None:
    """Console entry point: runs the CLI and maps errors to exit codes (1 no plan, 2 bad input)."""
    try:
        cli.main(standalone_mode=False)
    except NoSolution as exc:
        click.echo(json.dumps(exc.to_json()))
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

"""The ``dualarm`` command line: parse, call one library function, print. Nothing else."""

from __future__ import annotations

import json
import sys

import click

from . import __version__
from .errors import DualarmError, NoSolution


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dualarm")
def cli() -> None:
    """Dual-arm manipulation planning: stable placements, grasps, handovers and regrasps."""


def main() -> None:
    """Console entry point: runs the CLI and maps dualarm errors to exit codes (1 no plan, 2 bad input)."""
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
        click.echo("Aborted.", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(2 if exc.exit_code != 0 else 0)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)

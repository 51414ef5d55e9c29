"""What the commands share: path and scene options, joint values from the command line, notes and progress on stderr."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import click

from ..errors import InputError
from ..io.jsonfile import loads_json

PATH = click.Path(path_type=Path, dir_okay=True)
scene_option = click.option("--scene", "scene_file", required=True, type=PATH, metavar="SCENE.toml",
                            help="Scene file: the robot and the fixtures.")


def echo_json(obj: dict, pretty: bool = False) -> None:
    """One answer on stdout: one JSON line, or indented with ``pretty``."""
    click.echo(json.dumps(obj, indent=2 if pretty else None))


def note(lines) -> None:
    """Notes for the user on stderr, one ``Note: ...`` line each."""
    for line in lines:
        click.echo(f"Note: {line}", err=True)


def joint_values(text: str, flag: str) -> dict:
    """A JSON object of joint values by name, from the command line (the values are checked by the robot)."""
    values = loads_json(text, flag, 'give an object of joint values by name, e.g. \'{"right_s0": 0.1}\'')
    if not isinstance(values, dict):
        raise InputError(f"{flag}: expected a JSON object of joint values by name, got {type(values).__name__}")
    return values


def contact_flags(given: dict) -> dict:
    """The contact flags given (``--friction``, ``--sink-allowance``, ``--band`` by their ContactParams name; None: not
    given), each a finite number within its one range (:data:`~dualarm_cli.params.RANGES`, as in ``--params``), else an
    InputError naming the flag and the range."""
    import math

    from ..params import RANGES, ContactParams

    for key, value in given.items():
        limits = RANGES[ContactParams][key]
        if value is not None and not (math.isfinite(value) and limits.holds(value)):
            raise InputError(f"--{key.replace('_', '-')} {value!r}: must be a number {limits}"
                             f"{' (m)' if key != 'friction' else ''}")
    return {key: value for key, value in given.items() if value is not None}


SEED = click.IntRange(0, 2**64 - 1)   # --seed: numpy's and OMPL's seeds are unsigned, at most 64 bits


def check_workers(workers: int) -> int:
    """``--workers``: 0 (one per core) or positive; more than the machine's cores is capped at them, with a note."""
    if workers < 0:
        raise InputError(f"--workers {workers}: must be 0 (one per core) or a positive number")
    cores = os.cpu_count() or 1
    if workers > cores:
        note([f"--workers {workers}: this machine has {cores} cores; using {cores} worker processes"])
        return cores
    return workers


class Progress:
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

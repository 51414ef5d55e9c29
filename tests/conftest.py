"""Shared helpers: run the CLI as a user would, in a subprocess."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args, input=None, cwd=ROOT):
    """Run ``dualarm ARGS`` and return the CompletedProcess (text mode)."""
    return subprocess.run([sys.executable, "-m", "dualarm_cli", *map(str, args)], capture_output=True,
                          text=True, input=input, cwd=cwd, timeout=300)


@pytest.fixture
def dualarm():
    return run_cli

"""The progress of a plan-pickplace query on stderr: its stage, the edges evaluated, the motions planned, the best cost.

On a terminal one line rewritten in place (``\\r``) at most five times a second and cleared at
the end; elsewhere (``--progress`` with stderr piped) one line a second. Never on stdout.
"""

from __future__ import annotations

import sys
import time

import click


class QueryProgress:
    """``progress(clock)`` for the query's ``QueryClock`` (planning.graph.query): what it is doing, rate-limited.

    ``label`` prefixes each line (a batch's query id); ``stream`` (default stderr) is where
    it goes, rewritten in place when it is a terminal.
    """

    def __init__(self, label: str = "", stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every = 0.2 if self.tty else 1.0          # s between two lines
        self.label = label
        self.last = -float("inf")
        self.width = 0

    def __call__(self, clock) -> None:
        now = time.perf_counter()
        if now - self.last < self.every:
            return
        self.last = now
        limit = "" if clock.time_limit is None else f" of {clock.time_limit:g}"
        best = "none yet" if clock.best is None else f"{clock.best:.2f} s"
        text = (f"{self.label}{clock.stage}: {clock.edges} edges evaluated, {clock.motions} motions planned, "
                f"best plan {best}; {now - clock.started:.1f} s{limit}")
        if self.tty:
            click.echo("\r" + text.ljust(self.width), file=self.stream, nl=False)
            self.width = len(text)
        else:
            click.echo(text, file=self.stream)
        self.stream.flush()

    def close(self) -> None:
        """Clear the terminal's line (nothing to do elsewhere)."""
        if self.tty and self.width:
            click.echo("\r" + " " * self.width + "\r", file=self.stream, nl=False)
            self.width = 0

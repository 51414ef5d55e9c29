"""Every example of the README, run as a user runs it, in order: its exit status and wall time.

The README's fenced blocks are cut into commands (a line ending in ``\\``, a line starting with ``|``, a
line after one ending in ``|`` and a heredoc's body continue the command before). Skipped, and listed
as such: a synopsis (``[--flag ...]``, ``A|B`` alternatives, a placeholder file such as ``DB.h5`` or
``PLAN.json``), what needs what this machine does not give a script (``make``: the README's own first
lines; a dask cluster; a server that runs until stopped: ``dualarm view`` without ``--record``,
``http.server``), and a file the user brings (``part_in_mm.stl``).

A command passes when it exits 0, or with a status its comments allow (an example of a refusal:
``exit N`` in the comment lines right above it, an ``Error:`` (2) or ``Failed:`` (1) right after
it), and prints no traceback. Its time limit is what its planning commands may take
(``--time-limit``, else their defaults: 10 s plan-pickplace and plan-place, 5 s plan-motion) plus
1 s each; a ``--queries`` batch counts each of its lines' limits, and a pipeline into ``dualarm check`` has the
check's time too, so neither is judged. The limits
count from a query's start after its set-up (docs/contract.md), so ``wall`` includes each
process's start-up (imports, databases, about 1-2 s idle) that the limit does not: ``over`` marks
a command past its limits plus that start-up as measured by ``--startup``.

    .venv/bin/python bench/readme.py [--root CHECKOUT] [--only WORD] [--startup S] [--timeout S]

Run it in a checkout whose ``databases/`` may be written (the examples build their own databases;
``make demo``'s come first, as the README says). It prints one line per command and a summary.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_LIMITS = {"plan-pickplace": 10.0, "plan-place": 10.0, "plan-motion": 5.0}
PLACEHOLDER = re.compile(r"\b[A-Z][A-Z_]*\.(?:h5|json|toml|png|glb|jsonl|viser|stl)\b|\b(?:MESH|ROBOT|DIR_OR_LIST)\b")
SKIPS = (("make ", "the README's own set-up"), ("dask ", "a dask cluster"), ("part_in_mm.stl", "the user's own file"),
         ("/shared/", "a cluster's shared folder"), ("http.server", "a server that runs until stopped"),
         ("dualarm plan-pickplace ... |", "a synopsis"))
EXPECT = re.compile(r"\bexits? (\d)\b")


def commands(readme: str) -> list[tuple[str, set[int]]]:
    """(command, the exit statuses its comments allow) of every fenced block, in order: 0, any ``exit N`` of the
    comment lines right above it, 2 where the line right after it shows an ``Error:``, 1 a ``Failed:``."""
    out = []
    for block in re.findall(r"```[a-z]*\n(.*?)```", readme, flags=re.S):
        current, before, heredoc = [], [], None
        lines = block.splitlines() + [""]
        for k, line in enumerate(lines):
            stripped = line.strip()
            if heredoc is not None:
                current.append(line)
                heredoc = None if stripped == heredoc else heredoc
                continue
            if current and not (unfinished("\n".join(current)) or stripped.startswith("|")):
                after = next((x.strip() for x in lines[k:] if x.strip()), "")
                allowed = {0} | {int(n) for n in EXPECT.findall(" ".join(before))}
                allowed |= {2} if after.startswith("# Error:") else {1} if after.startswith("# Failed:") else set()
                out.append(("\n".join(current), allowed))
                current, before = [], []
            if not stripped:
                before = []
            elif stripped.startswith("#") and not current:
                before.append(stripped)
            else:
                current.append(line)
                marker = re.search(r"<<'?(\w+)'?", line)
                heredoc = marker.group(1) if marker else None
    return out


def unfinished(command: str) -> bool:
    """Whether the shell reads on after ``command``: a last line ending in ``\\`` or ``|``, or a quote left open."""
    if command.rstrip().endswith(("\\", "|")):
        return True
    try:
        shlex.split(command, comments=True)
    except ValueError:
        return True
    return False


def skipped(command: str) -> str | None:
    """Why ``command`` is not run, else None."""
    first = command.splitlines()[0]
    if " [--" in command or re.search(r"\w\|\w+\|\w", first) or PLACEHOLDER.search(command):
        return "a synopsis"
    if re.search(r"\bdualarm view\b", command) and "--record" not in command:
        return "a server that runs until stopped"
    return next((why for word, why in SKIPS if word in command), None)


def limit(command: str) -> float | None:
    """The seconds ``command``'s planning commands may take (each its limit plus 1 s); None for a batch, or where
    another command of ours runs too (``| dualarm check -``: its time has no limit)."""
    others = set(re.findall(r"\bdualarm ([a-z-]+)", command)) - set(DEFAULT_LIMITS)
    if "--queries" in command or others:
        return None
    total, found = 0.0, False
    for part in re.split(r"\|(?!\|)", command):
        name = next((n for n in DEFAULT_LIMITS if re.search(rf"\bdualarm {n}\b", part)), None)
        if name is None:
            continue
        given = re.search(r"--time-limit\s+([0-9.]+)", part)
        total += (float(given.group(1)) if given else DEFAULT_LIMITS[name]) + 1.0
        found = True
    return total if found else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=ROOT, help="the checkout to run in (its README and databases/)")
    ap.add_argument("--only", default=None, help="run only commands containing this word")
    ap.add_argument("--startup", type=float, default=2.0, help="s a process's start-up may add to its limit")
    ap.add_argument("--timeout", type=float, default=900.0, help="s after which a command is stopped")
    args = ap.parse_args()
    env = {**os.environ, "PATH": f"{args.root / '.venv' / 'bin'}:{os.environ['PATH']}"}
    rows = []
    for command, allowed in commands((args.root / "README.md").read_text()):
        head = " ".join(command.split())[:90]
        why = skipped(command)
        if why is None and args.only and args.only not in command:
            why = "not asked (--only)"
        if why is not None:
            rows.append("skip")
            print(f"skip  {head}  ({why})", flush=True)
            continue
        t0 = time.perf_counter()
        try:
            run = subprocess.run(["bash", "-o", "pipefail", "-c", command], cwd=args.root, env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=args.timeout)
            rc, crashed = run.returncode, "Traceback" in run.stderr
        except subprocess.TimeoutExpired:
            rc, crashed = "timeout", False
        wall = time.perf_counter() - t0
        bound = limit(command)
        over = bound is not None and wall > bound + args.startup * command.count("dualarm plan-")
        verdict = "FAIL" if rc not in allowed or crashed else "OVER" if over else "ok"
        rows.append(verdict)
        print(f"{verdict:5s} {head}  exit {rc} (allowed {sorted(allowed)}{', a traceback' if crashed else ''})"
              f"  {wall:.1f} s" + (f" (limits {bound:.0f} s)" if bound is not None else ""), flush=True)
    counts = {v: rows.count(v) for v in ("ok", "FAIL", "OVER", "skip")}
    print(f"\n{counts['ok']} ok, {counts['FAIL']} failed, {counts['OVER']} over their limits, {counts['skip']} skipped "
          f"of {len(rows)} commands")
    sys.exit(1 if counts["FAIL"] or counts["OVER"] else 0)


if __name__ == "__main__":
    main()

"""Opening a database (dualarm_cli/db/hdf5.py read_database: the layout check and the digest included), this
checkout against others, interleaved: each round runs one fresh process per checkout and database, in turn.

A process times its first ``read_database`` (what a command pays) and the median of 10 more (the file cached).
Prints the median over the rounds of both, per database and checkout. ``--checkout NAME=CODE[:FOLDER]``: another
checkout's code, reading the databases of the same names in FOLDER (default: this checkout's; an older schema needs
its own databases).

    PYTHONPATH=. .venv/bin/python bench/db_open.py --checkout main=/work/main --rounds 7 \
        databases/l_bracket.h5 databases/shelf_env.h5
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CHILD = """
import json, sys, time
from dualarm_cli.db.hdf5 import read_database
start = time.perf_counter(); read_database(sys.argv[1], None); first = time.perf_counter() - start
again = []
for _ in range(10):
    start = time.perf_counter(); read_database(sys.argv[1], None); again.append(time.perf_counter() - start)
print(json.dumps({"first": first, "again": sorted(again)[5]}))
"""


def open_times(checkout: Path, database: Path) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    out = subprocess.run([sys.executable, "-c", CHILD, str(database)], env=env, capture_output=True, text=True,
                         check=True, cwd=checkout)
    return json.loads(out.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("databases", nargs="+", type=Path)
    parser.add_argument("--checkout", action="append", default=[], metavar="NAME=CODE[:FOLDER]",
                        help="another checkout (its dualarm_cli) and the folder of its databases")
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    checkouts = {"this": (ROOT, None)}
    for text in args.checkout:
        name, _, where = text.partition("=")
        code, _, folder = where.partition(":")
        checkouts[name] = (Path(code).resolve(), Path(folder).resolve() if folder else None)
    times = {(db, name): [] for db in args.databases for name in checkouts}
    for _ in range(args.rounds):
        for db in args.databases:
            for name, (code, folder) in checkouts.items():
                times[db, name].append(open_times(code, (folder / db.name if folder else db).resolve()))
    print(f"{'database':<28}{'checkout':<10}{'first ms':>10}{'again ms':>10}")
    for (db, name), runs in times.items():
        print(f"{db.name:<28}{name:<10}{np.median([r['first'] for r in runs]) * 1e3:>10.1f}"
              f"{np.median([r['again'] for r in runs]) * 1e3:>10.1f}")


if __name__ == "__main__":
    main()

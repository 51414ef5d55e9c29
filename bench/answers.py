"""Every answer of the bench's queries, for comparing two commits: a refactor must leave them byte-identical.

The queries are those the other benchmarks ask, as a user asks them (the ``dualarm`` command,
``--queries`` batches, one process each):

- ``demo-100``: the 100 demo-cell queries of bench/scale.py (the L-bracket; bench/pickplace.py's 24
  pairs and the draws after them), postures only;
- ``graph-demo``: bench/graph.py's forced sequences on the first 8 pairs and the 3 kg runs on the
  last 6, postures only;
- ``graph-split``: bench/graph.py's 48 split-cell queries (the coarse L-bracket), postures only;
- ``motion-25``: bench/motion.py's 25 queries (the make-demo query and the 24 pairs) with motions;
- ``place``: ``plan-place`` of the L-bracket into the tray near 5 points and onto the V-groove and
  the shelf (all lines printed).

Each answer is written as one line ``{"set", "id", "exit", "answer"}`` with ``timing_s`` taken out
(the checkout's path replaced by ``ROOT`` and the virtualenv's by ``VENV``, so that two checkouts compare); ``--compare`` prints
the lines that differ between two such files.

Run: ``.venv/bin/python bench/answers.py --out FILE [--sets demo-100,...]`` (about 4 minutes; builds
the databases first if missing or stale, bench/pickplace.py's ``stale``), then ``.venv/bin/python bench/answers.py --compare OLD NEW``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import pickplace as triple  # noqa: E402  (the demo cell's queries)

from dualarm_cli.poses import pose_to_json  # noqa: E402

DUALARM = [sys.executable, "-m", "dualarm_cli"]
SETS = ("demo-100", "graph-demo", "graph-split", "motion-25", "place")


def demo_queries(n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """bench/scale.py's throughput queries: bench/pickplace.py's draws (seed 0) repeated to ``n``."""
    rng = np.random.default_rng(0)
    queries = []
    while len(queries) < n:
        queries += triple.pairs(rng)
    return [(T_start, T_goal) for _, T_start, T_goal in queries[:n]]


def line(k, T_start, T_goal, **fields) -> str:
    return json.dumps({"id": k, "start": pose_to_json(T_start), "goal": pose_to_json(T_goal), **fields})


def batches() -> dict[str, list[tuple[list[str], list[str]]]]:
    """Each set's batches: (query lines, extra flags of the ``plan-pickplace --queries`` command)."""
    import graph as graph_bench

    demo = demo_queries(100)
    pairs24 = demo[:24]
    forced = [line(f"{s}/{k}", *pairs24[k], strategy=s) for s, first in graph_bench.RUNS[1:] for k in range(first)]
    heavy = [line(f"heavy-{s}/{k}", *pairs24[k], strategy=s, mass=graph_bench.HEAVY)
             for s in graph_bench.HEAVY_RUNS for k in range(18, 24)]
    graph_bench.ensure_coarse_database()
    split = [line(k, T_s, T_g) for k, (_, T_s, T_g) in enumerate(graph_bench.split_queries(np.random.default_rng(0)))]
    _, T_s, T_g = triple.demo_query()
    motion = [line("make demo", T_s, T_g)] + [line(k, *q) for k, q in enumerate(pairs24)]
    demo_db = ["--object-db", str(triple.OBJECT_DB), "--scene", str(triple.SCENE)]
    return {
        "demo-100": [([line(k, *q) for k, q in enumerate(demo)], [*demo_db, "--postures-only"])],
        "graph-demo": [(forced + heavy, [*demo_db, "--postures-only"])],
        "graph-split": [(split, ["--object-db", str(graph_bench.COARSE_DB), "--scene", str(graph_bench.SPLIT),
                                 "--postures-only"])],
        "motion-25": [(motion, demo_db)],
    }


def place_commands() -> list[tuple[str, list[str]]]:
    for name in ("v_groove", "shelf"):
        triple.ensure_database(ROOT / "databases" / f"{name}_env.h5",
                               ["--environment", f"objects/fixtures/{name}.stl"], robot=False)
    tray = ["--env-db", str(triple.TRAY_DB), "--env-pose", "0.65,0.65,-0.18,0,0,0,1"]
    out = [(f"tray {p}", [*tray, "--point", p, "--top", "20"])
           for p in ("0,0,0.01", "0.04,0.02,0.01", "-0.05,-0.03,0.01", "0.02,-0.02,0.01", "0,0.03,0.02")]
    out += [(f"{name} {p}", ["--env-db", str(ROOT / "databases" / f"{name}_env.h5"), "--point", p, "--top", "20"])
            for name, p in (("v_groove", "0,0,0.02"), ("shelf", "0,0,0.05"))]
    return out


def normalized(answer: dict) -> dict:
    answer.pop("timing_s", None)
    text = json.dumps(answer).replace(str(Path(sys.prefix).resolve()), "VENV")   # the robot's files in the venv
    return json.loads(text.replace(str(ROOT), "ROOT"))


def run_sets(names: list[str], out: Path) -> None:
    triple.ensure_databases()
    rows = []
    plans = batches() if set(names) - {"place"} else {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in [n for n in names if n != "place"]:
            for lines, flags in plans[name]:
                file = Path(tmp) / "queries.jsonl"
                file.write_text("\n".join(lines) + "\n")
                r = subprocess.run([*DUALARM, "plan-pickplace", *flags, "--queries", str(file)], cwd=ROOT,
                                   capture_output=True, text=True)
                answers = [json.loads(a) for a in r.stdout.splitlines()]
                assert len(answers) == len(lines), r.stderr[-2000:]
                rows += [{"set": name, "id": a.get("id"), "exit": r.returncode, "answer": normalized(a)}
                         for a in answers]
                print(f"{name}: {sum(a['status'] == 'ok' for a in answers)}/{len(answers)} with a plan", flush=True)
    if "place" in names:
        for label, flags in place_commands():
            r = subprocess.run([*DUALARM, "plan-place", "--object-db", str(triple.OBJECT_DB), *flags], cwd=ROOT,
                               capture_output=True, text=True)
            rows += [{"set": "place", "id": f"{label}/{k}", "exit": r.returncode, "answer": normalized(json.loads(a))}
                     for k, a in enumerate(r.stdout.splitlines())]
            print(f"place {label}: exit {r.returncode}, {len(r.stdout.splitlines())} lines", flush=True)
    out.write_text("".join(json.dumps(row, sort_keys=True) + "\n" for row in rows))
    print(f"{len(rows)} answers written to {out}")


def compare(old: Path, new: Path) -> int:
    def rows(path: Path) -> dict:
        return {(r["set"], str(r["id"])): r for r in map(json.loads, path.read_text().splitlines())}

    a, b = rows(old), rows(new)
    differ = [key for key in a if key in b and a[key] != b[key]]
    missing = sorted(set(a) ^ set(b))
    for key in differ:
        print(f"differs: {key[0]} {key[1]}")
    for key in missing:
        print(f"only in {'the first' if key in a else 'the second'}: {key[0]} {key[1]}")
    print(f"{len(a)} and {len(b)} answers; {len(differ)} differ, {len(missing)} in one file only")
    return 1 if differ or missing else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="write the answers here (JSON Lines)")
    parser.add_argument("--sets", default=",".join(SETS), help=f"comma-separated, of {', '.join(SETS)}")
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("OLD", "NEW"), help="compare two answer files")
    args = parser.parse_args()
    if args.compare:
        sys.exit(compare(*args.compare))
    if not args.out:
        parser.error("--out FILE or --compare OLD NEW")
    run_sets(args.sets.split(","), args.out)


if __name__ == "__main__":
    main()

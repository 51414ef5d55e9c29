"""The picture of a manipulation-graph search (``dualarm show --graph``): what the search evaluated for one query.

Columns are the object's states (the start, the table placements, DP's handover poses, the goal), each node a
marker coloured by the hands holding (right, left, both) and shaped by its phase (ready, arrived, joined); key
postures (a plan's steps) are large. Edges: every edge the search evaluated (grey), those whose two-handed posture
failed its lazy check (orange), the motions planned between key postures (green) and those that failed (red,
dashed), the nodes with no edge out where partial plans stopped (x), and the plan found (black, thick).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
import numpy as np  # noqa: E402

from ..planning.graph.trace import (CLOSED, MOTION_FAILED, POSTURE_FAILED, REQUEUED, SearchTrace,  # noqa: E402
                                    TraceNode)
from ..errors import InputError, NoSolution  # noqa: E402
from ..io.files import atomic_output  # noqa: E402
from .scene import GRASP_RGB  # noqa: E402

COLUMNS = ("start", "table", "dp", "goal")
COLUMN_WORDS = {"start": "start", "table": "table placements", "dp": "handover poses (DP)", "goal": "goal"}
HOLD_RGB = {"right": GRASP_RGB["right"], "left": GRASP_RGB["left"], "both": (0.45, 0.10, 0.55)}
PHASE_MARKER = {"ready": "o", "arrived": "s", "joined": "^"}
PHASE_SHIFT = {"ready": -0.18, "joined": 0.0, "arrived": 0.18}
EDGE_STYLE = {CLOSED: ((0.6, 0.6, 0.6), 0.5, "-"), REQUEUED: ((0.6, 0.6, 0.6), 0.5, "-"),
              POSTURE_FAILED: ((0.95, 0.55, 0.05), 0.9, "-"), MOTION_FAILED: ((0.85, 0.05, 0.05), 0.7, ":")}
MOTION_OK, MOTION_BAD, PLAN_RGB = (0.10, 0.60, 0.20), (0.85, 0.05, 0.05), (0.0, 0.0, 0.0)
_DPI = 100


def node_positions(nodes: Sequence[TraceNode]) -> dict[TraceNode, tuple[float, float]]:
    """(x, y) of every node: x its state's column (shifted by its phase), y its rank in the column (sorted by holding,
    state index, grasps, phase) spread over [0, 1]."""
    positions = {}
    for c, stage in enumerate(COLUMNS):
        column = sorted({n for n in nodes if n.stage == stage},
                        key=lambda n: (n.holding, n.index, n.grasps, n.phase))
        for rank, n in enumerate(column):
            y = 0.5 if len(column) == 1 else rank / (len(column) - 1)
            positions[n] = (c + PHASE_SHIFT[n.phase], y)
    return positions


def trace_words(trace: SearchTrace) -> str:
    """What the search did, in one line: edges by outcome, motions planned and failed, searches run."""
    counts = {o: sum(e.outcome == o for e in trace.edges) for o in (CLOSED, POSTURE_FAILED, MOTION_FAILED, REQUEUED)}
    failed = sum(not m.ok for m in trace.motions)
    return (f"{len(trace.edges)} edges evaluated in {trace.runs} A* runs ({counts[CLOSED]} closed, "
            f"{counts[POSTURE_FAILED]} postures failed, {counts[MOTION_FAILED]} into a failed motion, "
            f"{counts[REQUEUED]} re-queued at their planned cost); {len(trace.motions)} motions planned, "
            f"{failed} failed")


def draw_trace(trace: SearchTrace, title: str, out: Path, width: int, height: int) -> Path:
    """Draw ``trace`` into a ``width`` x ``height`` px PNG at ``out`` under ``title`` (written atomically)."""
    nodes = [e.target for e in trace.edges] + [e.source for e in trace.edges if e.source is not None]
    nodes += [m.source for m in trace.motions] + [m.target for m in trace.motions] + trace.path + trace.stopped
    xy = node_positions(nodes)
    font = max(6.0, min(width, height) / 60.0)
    fig = plt.figure(figsize=(width / _DPI, height / _DPI), dpi=_DPI)
    try:
        ax = fig.add_axes((0.03, 0.12, 0.94, 0.78))
        fig.text(0.5, 0.965, title, ha="center", va="center", fontsize=1.1 * font)
        fig.text(0.5, 0.925, trace_words(trace), ha="center", va="center", fontsize=0.85 * font)
        for outcome, (rgb, width_pt, style) in EDGE_STYLE.items():
            _lines(ax, [(e.source, e.target) for e in trace.edges if e.outcome == outcome and e.source is not None],
                   xy, rgb, width_pt, style, 1)
        _lines(ax, [(m.source, m.target) for m in trace.motions if m.ok], xy, MOTION_OK, 1.4, "-", 2)
        _lines(ax, [(m.source, m.target) for m in trace.motions if not m.ok], xy, MOTION_BAD, 1.6, "--", 3)
        _lines(ax, list(zip(trace.path, trace.path[1:])), xy, PLAN_RGB, 3.0, "-", 4)
        _nodes(ax, xy, set(trace.path), font)
        if trace.stopped:
            ends = np.array([xy[n] for n in set(trace.stopped)])
            ax.scatter(ends[:, 0], ends[:, 1], s=60, marker="x", color="black", linewidths=1.0, zorder=6)
        ax.set_xlim(-0.6, len(COLUMNS) - 0.4)
        ax.set_ylim(-0.08, 1.08)
        ax.set_xticks(range(len(COLUMNS)), [COLUMN_WORDS[c] for c in COLUMNS], fontsize=font)
        ax.set_yticks([])
        for side in ("top", "right", "left"):
            ax.spines[side].set_visible(False)
        fig.legend(handles=_legend(), loc="lower center", ncol=6, frameon=False, fontsize=0.8 * font)
        with atomic_output(Path(out), "--out") as tmp:
            fig.savefig(tmp, dpi=_DPI, format="png")
        return Path(out)
    finally:
        plt.close(fig)


def search_graph(object_db: Path, scene: Path, query_file: Path, out: Path, width: int, height: int, seed: int = 0,
                 time_limit: float = 10.0) -> dict:
    """Plan the one query of ``query_file`` (a ``--queries`` line, docs/contract.md "Batch queries") on
    ``object_db`` in ``scene`` with motions, recording the search, and draw it into ``out``; what was written and
    found (the plan's strategy and cost, or the no_plan reason)."""
    from ..contract.query import parse_query
    from ..io.meshes import check_readable_file
    from ..planning.graph.trace import SearchTrace
    from ..planning.pickplace import PickPlaceSession

    path = check_readable_file(Path(query_file), "--graph")
    lines = [line for line in path.read_text(encoding="utf-8", errors="replace").splitlines() if line.strip()]
    if len(lines) != 1:
        raise InputError(f"--graph {path}: holds {len(lines)} queries; give a file of one query line "
                         "(the --queries format of plan-pickplace)")
    query = parse_query(lines[0], f"--graph {path}: line 1")
    trace = SearchTrace()
    with PickPlaceSession(object_db, scene, workers=1) as session:
        try:
            plan = session.plan(query.T_world_start, query.goals, query.strategy or "auto", query.mass, seed,
                                time_limit=query.time_limit or time_limit, trace=trace)
            found = {"plan": {"strategy": plan.strategy, "cost_s": plan.cost_s, "steps": len(plan.steps)}}
            what = f"plan found: {plan.strategy}, {plan.cost_s:.2f} s"
        except NoSolution as exc:
            found = {"plan": None, "reason": exc.reason}
            what = "no plan: " + (exc.reason if len(exc.reason) < 90 else exc.reason[:87] + "...")
    draw_trace(trace, f"{path.name}: {what}", out, width, height)
    return {"status": "ok", "out": str(out), "edges": len(trace.edges), "motions": len(trace.motions),
            "motions_failed": sum(not m.ok for m in trace.motions), "searches": trace.runs, **found}


def _lines(ax, pairs, xy, rgb, width_pt: float, style: str, z: int) -> None:
    if pairs:
        ax.add_collection(LineCollection([(xy[a], xy[b]) for a, b in pairs], colors=[rgb], linewidths=width_pt,
                                         linestyles=style, zorder=z))


def _nodes(ax, xy, on_plan: set, font: float) -> None:
    """Every node's marker; the plan's key postures labelled."""
    for n, (x, y) in xy.items():
        size = 40 if n.key else 10
        ax.scatter([x], [y], s=size, marker=PHASE_MARKER[n.phase], color=HOLD_RGB[n.holding],
                   edgecolors="black" if n in on_plan else "none", linewidths=1.2, zorder=5)
        if n in on_plan and n.key:
            ax.annotate(n.label, (x, y), xytext=(4, 4), textcoords="offset points", fontsize=0.75 * font, zorder=6)


def _legend() -> list:
    marker = [Line2D([], [], ls="", marker="o", color=rgb, label=f"held by {h}") for h, rgb in HOLD_RGB.items()]
    marker += [Line2D([], [], ls="", marker=m, color="grey", label=p) for p, m in PHASE_MARKER.items()]
    return marker + [Line2D([], [], color=EDGE_STYLE[CLOSED][0], label="edge evaluated"),
                     Line2D([], [], color=EDGE_STYLE[POSTURE_FAILED][0], label="posture check failed"),
                     Line2D([], [], color=EDGE_STYLE[MOTION_FAILED][0], ls=":", label="edge into a failed motion"),
                     Line2D([], [], color=MOTION_OK, label="motion planned"),
                     Line2D([], [], color=MOTION_BAD, ls="--", label="motion failed"),
                     Line2D([], [], color=PLAN_RGB, lw=3, label="plan found"),
                     Line2D([], [], ls="", marker="x", color="black", label="no edge out (a partial plan stopped)")]

"""The path TOPP-RA times (docs/motion.md, "Timing with TOPP-RA"): candidate interpolants through the same planned rows.

Each query is planned once (the demo's query and, with ``--queries N``, the first N - 1 pairs of bench/pickplace.py in
the demo cell; ``--panda``: tests/test_motion.py's 5 kg two-handed carry of dual_panda, whose left approach ends at
left_panda_joint7's position limit). Its planned motions (as ``plan-pickplace`` hands them to the scheduler) are then
scheduled again with each candidate path through the rows of every stretch (motion/schedule.py, unchanged but for
the path), with no clipping of the rows into the joint limits:

- ``natural``: the natural cubic spline (``toppra.SplineInterpolator(bc_type="natural")``, main before this bench);
- ``natural x2``: the same with a knot inserted halfway along every interval (more knots near the corners);
- ``pchip``: each joint's monotone cubic (``scipy.interpolate.PchipInterpolator``; timing.py's path);
- ``makima``: the modified Akima cubic (``scipy.interpolate.Akima1DInterpolator(method="makima")``);
- ``bspline``: the clamped cubic B-spline with the rows as control points (blended straight segments: the path lies
  in the convex hull of every 4 consecutive rows and passes the first and last exactly);
- ``hybrid``: timing.py's path: natural, but PCHIP for each joint whose natural spline leaves its limits.

Reported per candidate and plan: the largest overshoot past a position limit, along the path (every 0.002 rad) and
on the rows sampled every control period; the largest deviation of the path from the polyline the validator checked
(all the stretch's rows, the blended corners' included), in joint space (rad) and through the continuous bound's
reach (``sum_j r_j |dq_j|``, the robot's reach without a held object, m; docs/clearance.md); the peak acceleration
ratio under the controller's quintic that `dualarm check` notes, its verdict, and the motion's duration.

Run: ``nice .venv/bin/python bench/paths.py [--queries N] [--panda] [--only NAME ...]`` (the demo query alone and
the panda query, every candidate: 13 minutes at load 7-10 on 2 cores; the checks take most of it).
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.interpolate import Akima1DInterpolator, BSpline, CubicSpline, PchipInterpolator
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pickplace as triple  # noqa: E402  (the demo cell's queries)
from dualarm_cli.check import check_plan  # noqa: E402
from dualarm_cli.errors import NoSolution  # noqa: E402
from dualarm_cli.motion import schedule as schedule_module, timing  # noqa: E402
from dualarm_cli.motion.records import Motion  # noqa: E402
from dualarm_cli.planning import pickplace as pickplace_module  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PANDA_DB = ROOT / "databases" / "l_bracket_dual_panda.h5"
PANDA_SCENE = ROOT / "scenes" / "dual_panda.toml"
SWEEP = 0.002        # rad: the path is evaluated so that no joint moves more than this between two points
POLYLINE = 0.0005    # rad: the checked polyline densified to this for the nearest-point queries


def _doubled(s: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mid = 0.5 * (s[:-1] + s[1:])
    s2 = np.sort(np.concatenate([s, mid]))
    return s2, np.stack([np.interp(s2, s, q[:, j]) for j in range(q.shape[1])], axis=1)


def _bspline(s: np.ndarray, q: np.ndarray) -> BSpline:
    k = min(3, len(s) - 1)
    inner = [np.mean(s[j:j + k]) for j in range(1, len(s) - k)]    # de Boor's averages of the rows' parameters
    knots = np.concatenate([[s[0]] * (k + 1), inner, [s[-1]] * (k + 1)])
    return BSpline(knots, q, k)


CANDIDATES = {       # (s, q, lower, upper) -> the path; only timing.py's own looks at the limits
    "natural": lambda s, q, *_: timing.Path(s, CubicSpline(s, q, axis=0, bc_type="natural")),
    "natural x2": lambda s, q, *_: timing.Path(s, CubicSpline(*_doubled(s, q), axis=0, bc_type="natural")),
    "pchip": lambda s, q, *_: timing.Path(s, PchipInterpolator(s, q, axis=0), smooth=False),
    "makima": lambda s, q, *_: timing.Path(s, Akima1DInterpolator(s, q, axis=0, method="makima")
                                           if len(s) > 2 else CubicSpline(s, q, axis=0), smooth=False),
    "bspline": lambda s, q, *_: timing.Path(s, _bspline(s, q)),
    "hybrid": timing.path_through,
}


class Probe:
    """Wraps the scheduler's ``_time`` and ``sample`` to measure every stretch it times: ``worst`` the largest
    overshoot along the path and on the rows (rad), and deviation from the checked polyline (rad, m)."""

    def __init__(self):
        self.time, self.sample = schedule_module._time, schedule_module.sample
        self.context = None
        self.worst = dict(path_over=0.0, rows_over=0.0, dev_rad=0.0, dev_m=0.0, dev_rad_corner=0.0, dev_m_corner=0.0)

    def install(self) -> None:
        schedule_module._time, schedule_module.sample = self._time, self._sample

    def _time(self, planner, segments, stretch, period, blend):
        cols = stretch.columns
        rows = np.vstack([segments[stretch.members[0]].q[:1, cols]] + [segments[k].q[1:, cols] for k in stretch.members])
        rows = rows[np.concatenate([[True], np.abs(np.diff(rows, axis=0)).max(axis=1) > 1e-12])]   # as parameterize
        self.context = (rows, planner.lower[cols], planner.upper[cols], planner.checker.reach()[cols])
        return self.time(planner, segments, stretch, period, blend)

    def _sample(self, timed, period, *args, **kwargs):
        out = self.sample(timed, period, *args, **kwargs)
        rows, lower, upper, reach = self.context
        path = timed.trajectory._path
        s0, s1 = path.path_interval
        ss = np.linspace(s0, s1, max(2, int(np.ceil((s1 - s0) / SWEEP)) + 1))
        q = np.tile(timed.q0, (len(ss), 1))
        q[:, timed.moving] = path(ss)
        w = self.worst
        w["path_over"] = max(w["path_over"], float(np.max(np.maximum(lower - q, q - upper))))
        w["rows_over"] = max(w["rows_over"], float(np.max(np.maximum(lower - out[0], out[0] - upper))))
        gap = _gaps(rows, timed.rows)[np.clip(np.searchsorted(path.s, ss, side="right") - 1, 0, len(path.s) - 2)]
        checked = _dense(rows)
        for key, at in (("", ~gap), ("_corner", gap)):       # along the rows; across a blended corner's gap
            if at.any():
                w["dev_rad" + key] = max(w["dev_rad" + key], float(np.max(cKDTree(checked).query(q[at])[0])))
                w["dev_m" + key] = max(w["dev_m" + key], float(np.max(
                    cKDTree(checked * reach).query(q[at] * reach, p=1)[0])))
        return out


def _gaps(rows: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """(len(kept) - 1,) bool: the intervals of the path's vertices ``kept`` (the stretch's ``rows`` less those left out
    near a blended corner, and repeated ones) that join two rows not consecutive in ``rows``."""
    index, j = [], 0
    for r in kept:
        while not np.array_equal(rows[j], r):
            j += 1
        index.append(j)
    return np.diff(index) > 1


def _dense(rows: np.ndarray) -> np.ndarray:
    """The polyline through ``rows`` (K, m) every ``POLYLINE`` rad (largest joint)."""
    return np.vstack([np.linspace(a, b, max(2, int(np.ceil(np.max(np.abs(b - a)) / POLYLINE)) + 1))
                      for a, b in zip(rows[:-1], rows[1:])])


def capture():
    """``pickplace.scheduled_motion`` keeping its planner and planned motions (the last call's) in ``CAPTURED``."""
    executed = pickplace_module.scheduled_motion

    def wrapped(planner, motions, clock=None):
        CAPTURED[:] = [planner, list(motions)]
        return executed(planner, motions, clock)
    pickplace_module.scheduled_motion = wrapped


CAPTURED: list = []


def measure(plan, planner, motions, scene, name: str) -> dict:
    """``plan``'s planned ``motions`` scheduled with candidate ``name``'s path, checked in ``scene``."""
    probe = Probe()
    original = timing.path_through
    timing.path_through = CANDIDATES[name]
    probe.install()
    try:
        period = planner.segments.params.control_period
        segments = schedule_module.schedule(planner.segments, motions, period, planner.segments.params.sequential)
    except NoSolution as exc:
        return dict(probe.worst, error=exc.reason[:120])
    finally:
        timing.path_through = original
        schedule_module._time, schedule_module.sample = probe.time, probe.sample
    timed = replace(plan, motion=Motion(plan.motion.joint_names, segments, period))
    report = check_plan(timed.to_json(), scene=scene)
    peak = next((float(m.group(1)) for n in report.notes if (m := re.search(r"accelerations peak at ([0-9.]+)", n))),
                float("nan"))
    failed = sorted({f.claim for f in report.failures})
    return dict(probe.worst, peak=peak, ok=report.ok, failed=failed, duration=float(timed.motion.duration))


def queries(count: int, panda: bool) -> list[tuple[str, object, object, dict]]:
    """(label, plan function, scene, keyword arguments) of each query."""
    out = [(f"{k + 1:2d} {label}", triple.OBJECT_DB, triple.SCENE, dict(T_world_start=T_start, T_world_goal=T_goal))
           for k, (label, T_start, T_goal) in enumerate([triple.demo_query(),
                                                         *triple.pairs(np.random.default_rng(0))][:count])]
    if panda:
        start, goal = np.eye(4), np.eye(4)
        start[:3, 3], goal[:3, 3] = [0.5, -0.2, 0.0301], [0.45, 0.0, 0.0301]
        out.append(("dual_panda 5 kg carry", PANDA_DB, PANDA_SCENE, dict(T_world_start=start, T_world_goal=goal,
                                                                           mass=5.0)))
    return out


def ensure_panda_database() -> None:
    """tests/test_motion.py's dual_panda database (500 grasps a hand, a 1 x 1 x 2 handover grid)."""
    if PANDA_DB.exists():
        return
    from dualarm_cli.builder import BuildParams, build_object_database
    from dualarm_cli.db.hdf5 import write_database
    from dualarm_cli.io.meshes import load_mesh
    from dualarm_cli.io.robotfile import load_robot_spec
    from dualarm_cli.params import GraspParams, RegraspParams

    small = BuildParams(grasp=GraspParams(max_grasps=500), regrasp=RegraspParams(handover_grid=(1, 1, 2)), workers=2)
    write_database(PANDA_DB, build_object_database(load_mesh(ROOT / "objects" / "l_bracket.stl"),
                                                   load_robot_spec("dual_panda"), None, small))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--queries", type=int, default=1, help="demo-cell queries: the demo's, then the pairs (1..25)")
    parser.add_argument("--panda", action="store_true", help="also tests/test_motion.py's dual_panda carry")
    parser.add_argument("--only", nargs="*", choices=list(CANDIDATES), default=list(CANDIDATES), metavar="NAME",
                        help=f"candidates to measure (default all: {', '.join(CANDIDATES)})")
    args = parser.parse_args()
    triple.ensure_databases()
    if args.panda:
        ensure_panda_database()
    capture()
    print(f"{'query':<24} {'path':<11} {'over path':>9} {'over rows':>9} {'dev rad':>8} {'dev mm':>7} {'corner':>8} {'mm':>7} "
          f"{'peak':>5} {'dur s':>6}  check")
    summary = {name: [] for name in args.only}
    for label, db, scene, kwargs in queries(args.queries, args.panda):
        try:
            plan = pickplace_module.plan_pickplace(db, scene, workers=1, **kwargs)
        except NoSolution as exc:
            print(f"{label:<24} no plan: {exc.reason[:100]}")
            continue
        planner, motions = CAPTURED
        for name in args.only:
            r = measure(plan, planner, motions, scene, name)
            summary[name].append(r)
            verdict = r.get("error") or ("pass" if r["ok"] else "FAIL " + ", ".join(r["failed"]))
            print(f"{label:<24} {name:<11} {r['path_over'] * 1e3:7.3f}mr {r['rows_over'] * 1e3:7.3f}mr "
                  f"{r['dev_rad']:8.4f} {r['dev_m'] * 1e3:7.2f} {r['dev_rad_corner']:8.4f} {r['dev_m_corner'] * 1e3:7.2f} "
                  f"{r.get('peak', np.nan):5.2f} "
                  f"{r.get('duration', np.nan):6.2f}  {verdict}", flush=True)
    for name, rows in summary.items():
        done = [r for r in rows if "peak" in r]
        if done:
            print(f"{name:<11} over {len(done)} plans: peak ratio max {max(r['peak'] for r in done):.3f}, median "
                  f"{np.median([r['peak'] for r in done]):.3f}; pass {sum(r['ok'] for r in done)}/{len(done)}; "
                  f"duration median {np.median([r['duration'] for r in done]):.2f} s; largest overshoot "
                  f"{max(r['path_over'] for r in done) * 1e3:.3f} mrad; deviation max "
                  f"{max(r['dev_rad'] for r in done):.4f} rad, {max(r['dev_m'] for r in done) * 1e3:.2f} mm")


if __name__ == "__main__":
    main()

"""A ``motion`` in the docs/contract.md format added to an existing plan by straight joint-space
interpolation between its steps (no motion planner, no collision checking).

A stand-in for the motion layer's output, for tests/test_render.py and bench/render.py,
until `plan-pickplace` writes motions itself. Segments: ``transit`` from the robot's home
to the first step; between consecutive steps ``transfer`` held by the arms holding in both
(``place`` where none does: the object rests); ``retreat`` from the last step back home.
Rows every ``dt`` seconds; each segment starts with the row that ended the previous one, at
the same time (or ``pause`` seconds later).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dualarm_cli.io.robotfile import load_robot_spec


def with_interpolated_motion(plan_path: Path, out: Path, rows: int = 12, dt: float = 0.05,
                             pause: float = 0.0) -> Path:
    """Write the plan at ``plan_path`` with a ``motion`` of ``rows`` rows a segment to ``out``."""
    plan = json.loads(Path(plan_path).read_text())
    steps = plan["steps"]
    names = list(steps[0]["q"])
    home = dict(steps[0]["q"])
    home.update({k: v for k, v in load_robot_spec(plan["robot"]["description"]).home.items() if k in home})
    ends = [home] + [s["q"] for s in steps] + [home]
    segments, t0 = [], 0.0
    for k, (a, b) in enumerate(zip(ends[:-1], ends[1:])):
        qa, qb = np.array([a[n] for n in names]), np.array([b[n] for n in names])
        s = np.linspace(0.0, 1.0, rows)[:, None]
        segment = {"t": (t0 + dt * np.arange(rows)).tolist(), "q": ((1 - s) * qa + s * qb).tolist()}
        if k == 0:
            segment.update(kind="transit", holding={}, object_pose=plan["start"])
        elif k == len(steps):
            segment.update(kind="retreat", holding={}, object_pose=steps[-1]["object_pose"])
        else:
            before, after = steps[k - 1], steps[k]
            holding = {side: h for side, h in before["holding"].items() if side in after["holding"]}
            segment.update(kind="transfer" if holding else "place", holding=holding)
            if not holding:
                segment["object_pose"] = before["object_pose"]
        segments.append(segment)
        t0 = segment["t"][-1] + pause
    plan["motion"] = {"joint_names": names, "segments": segments}
    out.write_text(json.dumps(plan))
    return out

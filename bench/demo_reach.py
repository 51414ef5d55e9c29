"""Rough reach map of Baxter's arms over the demo table (the numbers quoted in scenes/demo.toml).

    .venv/bin/python bench/demo_reach.py [SAMPLES_PER_ARM]

Samples random joint vectors of each arm within its limits (seed 0), keeps the tool
poses whose approach axis points down (tool z . world z < -0.85) and whose tool point
is 1..12 cm above the table top, and prints which arm reaches each 5 x 10 cm cell of
the table (R, L, both, or '.'). Collisions are ignored, so this over-estimates reach.
"""

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.io.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]


def tool_points_pointing_down(spec, side: str, samples: int, rng) -> np.ndarray:
    """World positions ``(P, 3)`` of the tool frame over random joint vectors, approach axis down."""
    model = pin.buildModelFromUrdf(str(spec.urdf))
    data = model.createData()
    arm = spec.arms[side]
    frame = model.getFrameId(arm.tool_frame)
    idx = [model.joints[model.getJointId(j)].idx_q for j in arm.joints]
    lo, hi = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
    q = pin.neutral(model)
    points = []
    for _ in range(samples):
        q[idx] = rng.uniform(lo, hi)
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[frame]
        if M.rotation[2, 2] < -0.85:
            points.append(M.translation.copy())
    return np.array(points)


def main(samples: int) -> None:
    scene = load_scene(ROOT / "scenes" / "demo.toml")
    table = next(f for f in scene.fixtures if f.name == "table")
    top = table.T_world_fixture[2, 3]
    spec = load_robot_spec(scene.robot)
    rng = np.random.default_rng(0)
    reach = {side: tool_points_pointing_down(spec, side, samples, rng) for side in ("right", "left")}
    xs, ys = np.arange(0.35, 1.26, 0.05), np.arange(-0.8, 0.81, 0.1)
    print(f"table top z = {top:.2f}; {samples} samples per arm; rows x (m), columns y (m):")
    print("      " + " ".join(f"{y:+.1f}" for y in ys))
    for x in xs:
        cells = []
        for y in ys:
            mark = ""
            for side, P in reach.items():
                inside = ((np.abs(P[:, 0] - x) < 0.025) & (np.abs(P[:, 1] - y) < 0.05)
                          & (P[:, 2] > top + 0.01) & (P[:, 2] < top + 0.12))
                mark += side[0].upper() if inside.any() else "."
            cells.append(mark.center(4))
        print(f"{x:.2f}  " + " ".join(cells))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 300_000)

"""The jaw-width step's cost in grasp planning on the 4 cm sphere of 327,680 faces (issue 24).

``plan_grasps`` of the right hand (default GraspParams: 500 grasps) on ``trimesh.creation.icosphere(7, 0.02)``; prints
the CPU seconds of ``plan_grasps`` and of its ``measure_widths`` (grasping/jaw.py) call, and the grasps. Run it with
each checkout's code in turn (``PYTHONPATH=CHECKOUT``) to compare them; ``--save FILE`` writes the widths, tool poses
and contacts (npy) to compare the answers.

    PYTHONPATH=. .venv/bin/python bench/jaw_width.py [--save FILE]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from dualarm_cli.geometry.clusters import cluster_mesh
from dualarm_cli.grasping import candidates
from dualarm_cli.io.meshes import load_mesh
from dualarm_cli.io.robotfile import load_robot_spec
from dualarm_cli.params import GraspParams
from dualarm_cli.robot.hand import load_hand
from dualarm_cli.robot.model import load_robot


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--save", type=Path, help="write the grasps' widths, tool poses and contacts here (npy)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sphere.stl"
        trimesh.creation.icosphere(7, 0.02).export(path)
        part = load_mesh(path)
    clusters = cluster_mesh(part.vertices, part.faces, "object", hull_vertices=part.hull.vertices)
    hand = load_hand(load_robot(load_robot_spec("baxter")), "right")
    spent, measure = [], candidates.measure_widths

    def timed(*a):
        start = time.process_time()
        out = measure(*a)
        spent.append(time.process_time() - start)
        return out

    candidates.measure_widths = timed
    start = time.process_time()
    grasps = candidates.plan_grasps(part, clusters, hand, GraspParams())
    total = time.process_time() - start
    print(f"{len(part.faces)} faces, {grasps.count} grasps ({int((grasps.source == 0).sum())} planar): plan_grasps "
          f"{total:.2f} s CPU, of it measure_widths {sum(spent):.2f} s")
    if args.save:
        np.save(args.save, np.concatenate([grasps.width, grasps.T_object_tool.ravel(), grasps.contacts.ravel()]))


if __name__ == "__main__":
    main()

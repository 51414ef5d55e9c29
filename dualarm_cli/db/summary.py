"""A human-readable summary of a database, for ``dualarm inspect``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .hdf5 import Database


@dataclass(frozen=True)
class Summary:
    """Counts and provenance of one database."""

    path: str
    attrs: dict[str, Any]
    counts: dict[str, int]
    mass: float
    com: list[float]

    def as_dict(self) -> dict[str, Any]:
        return {"path": self.path, "counts": self.counts, "mass": self.mass, "com": self.com,
                "attrs": self.attrs}

    def text(self) -> str:
        a, c = self.attrs, self.counts
        lines = [f"{self.path}: {a['kind']} database (schema {a['schema_version']}, dualarm {a.get('dualarm_version')})",
                 f"  mesh: {a.get('mesh_path')} (scale {a.get('mesh_scale')}, sha256 {str(a.get('mesh_sha256'))[:12]})",
                 f"        {c['vertices']} vertices, {c['faces']} faces, "
                 + ("watertight" if a.get("mesh_watertight") else "not watertight")]
        if a["kind"] == "object":
            source = "mesh" if a.get("mesh_com_source") == "mesh" else "convex hull"
            lines.append(f"  mass {self.mass:.4g} kg ({'given' if a.get('mass_given') else 'from volume and density'}), "
                         f"centre of mass [{', '.join(f'{v:.4f}' for v in self.com)}] m (from the {source})")
            lines.append(f"  robot: {a.get('robot_name')} ({a.get('robot_path')}, sha256 {str(a.get('robot_sha256'))[:12]})")
        lines.append(f"  clusters: {c['clusters']} (convex {c['convex']}, flat {c['flat']}, concave {c['concave']}), "
                     f"{c['contacting']} Contacting")
        if a["kind"] == "object":
            for side in ("right", "left"):
                lines.append(f"  grasps ({side} hand): {c[f'grasps_{side}']} ({c[f'planar_{side}']} planar, "
                             f"{c[f'antipodal_{side}']} antipodal)")
            lines.append(f"  regrasp set: {c['handover_poses']} handover poses, reachable grasps right "
                         f"{c['reachable_right']}, left {c['reachable_left']} (over all poses); "
                         f"{c['free_hand_pairs']} right/left grasp pairs with the hands apart; "
                         f"{c['rest_poses']} rest poses")
        params = {k: v for k, v in a.items() if "." in k}
        lines.append("  parameters: " + ", ".join(f"{k}={_short(v)}" for k, v in sorted(params.items())))
        return "\n".join(lines)


def _short(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def summarise(db: Database) -> Summary:
    """The :class:`Summary` of a database read with :func:`~dualarm_cli.db.hdf5.read_database`."""
    cl = db.clusters
    counts = {"vertices": int(len(db.mesh.vertices)), "faces": int(len(db.mesh.faces)), "clusters": cl.count,
              "convex": int(np.sum(cl.convexity == 1)), "flat": int(np.sum(cl.convexity == 0)),
              "concave": int(np.sum(cl.convexity == -1)), "contacting": int(np.sum(cl.contacting))}
    if db.grasps is not None:
        counts.update(grasp_counts(db))
    return Summary(path=str(db.path), attrs=db.attrs, counts=counts, mass=float(db.mesh.mass),
                   com=[float(v) for v in db.mesh.com])


def grasp_counts(db: Database) -> dict[str, int]:
    """Counts of an object database's grasps (per hand and sampler) and regrasp set."""
    from ..grasping.candidates import ANTIPODAL, PLANAR

    counts = {}
    for side, g in db.grasps.items():
        counts[f"grasps_{side}"] = g.count
        counts[f"planar_{side}"] = int(np.sum(g.source == PLANAR))
        counts[f"antipodal_{side}"] = int(np.sum(g.source == ANTIPODAL))
    dp = db.regrasp
    counts["handover_poses"] = int(len(dp.T_world_object))
    for side, r in dp.reach.items():
        counts[f"reachable_{side}"] = r.count
    counts["free_hand_pairs"] = int(dp.pairs_free().sum())
    counts["rest_poses"] = int(len(dp.T_plane_object))
    return counts

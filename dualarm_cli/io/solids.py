"""One rigid part from a closed mesh of several shells: cavities, overlapping or touching shells, separate bodies.

A mesh file often holds several closed shells: a hollow part (a shell wholly inside another is a
cavity), a convex decomposition or a multi-body CAD export (shells that overlap or touch: one
physical solid whose volume and centre of mass would count the overlap twice), or several
bodies side by side (which cannot be picked as one). :func:`one_solid` tells these apart and
joins the overlapping and touching shells by a boolean union (manifold3d, through trimesh's
boolean engine). Metres.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..part import coal_mesh

if TYPE_CHECKING:
    import trimesh

TOUCH = 1e-6       # m: shells this close touch (a CAD export's faces shared to float32 round-off) and are one part
MAX_SHELLS = 256   # more shells than this are loose pieces, not a part (each pair is measured)


def one_solid(mesh: trimesh.Trimesh, what: str) -> tuple[trimesh.Trimesh, str | None]:
    """The closed ``mesh`` as one solid, and a note when its shells were joined (else None).

    Shells are the edge-connected pieces of the surface. A shell wholly inside another one is a
    cavity (turned to face into it). The other shells must form one group in which each overlaps
    or touches (within :data:`TOUCH`) another: they are joined by a boolean union, their cavities
    subtracted. Shells apart are an :class:`InputError` naming the gap between the nearest two.
    A mesh that is not closed, or of one shell, is returned as it is.
    """
    import trimesh

    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    count = int(labels.max()) + 1 if len(labels) else 0
    if count <= 1 or not mesh.is_watertight:
        return mesh, None
    if count > MAX_SHELLS:
        raise InputError(f"{what}: consists of {count} separate pieces, not one solid; give one part per file "
                         "(remove the loose pieces)")
    shells = [mesh.submesh([np.flatnonzero(labels == k)], append=True) for k in range(count)]
    for shell in shells:
        if shell.volume < 0:
            shell.invert()
    gaps = _gaps(shells)
    cavity_of = _cavities(shells, gaps)
    outer = [k for k in range(count) if cavity_of[k] < 0]
    groups = _groups(gaps[np.ix_(outer, outer)])
    if groups.max() > 0:
        between = gaps[np.ix_(outer, outer)][groups[:, None] != groups[None, :]]
        raise InputError(f"{what}: consists of {int(groups.max()) + 1} separate parts, not one solid (the nearest "
                         f"two are {float(between.min()) * 1000:.3g} mm apart: more than {TOUCH * 1000:g} mm); give "
                         "one part per file, or join them so that they touch")
    if len(outer) == 1:
        return _with_cavities(mesh, labels, np.flatnonzero(cavity_of >= 0)), None
    solids = [_subtract(shells[a], [shells[k] for k in np.flatnonzero(cavity_of == a)]) for a in outer]
    union = trimesh.boolean.union(solids, engine="manifold")
    if not union.is_watertight or union.volume <= 0:
        raise InputError(f"{what}: its {len(outer)} overlapping shells could not be joined into one closed solid; "
                         "join them with a boolean union in a CAD program")
    return union, (f"{what}: its {len(outer)} closed shells overlap or touch: they were joined into one solid by "
                   f"a boolean union (volume {union.volume * 1e6:.4g} cm^3; the shells' sum "
                   f"{sum(s.volume for s in solids) * 1e6:.4g} cm^3)")


def _gaps(shells: list[trimesh.Trimesh]) -> np.ndarray:
    """``(S, S)`` coal's distance (m) between each two shells: 0 where their surfaces meet or cross, inf on
    the diagonal."""
    import coal

    bvh = [coal_mesh(s.vertices, s.faces) for s in shells]
    gaps = np.full((len(shells), len(shells)), np.inf)
    identity = coal.Transform3s()
    for a in range(len(shells)):
        for b in range(a + 1, len(shells)):
            hit = coal.collide(bvh[a], identity, bvh[b], identity, coal.CollisionRequest(), coal.CollisionResult())
            gaps[a, b] = gaps[b, a] = 0.0 if hit else max(coal.distance(
                bvh[a], identity, bvh[b], identity, coal.DistanceRequest(), coal.DistanceResult()), 0.0)
    return gaps


def _cavities(shells: list[trimesh.Trimesh], gaps: np.ndarray) -> np.ndarray:
    """``(S,)`` the shell each shell is a cavity of (wholly inside it, their surfaces apart), -1 for none."""
    cavity_of = np.full(len(shells), -1)
    for a, shell in enumerate(shells):
        for b, other in enumerate(shells):
            if b != a and gaps[a, b] > 0 and np.all(shell.bounds[0] >= other.bounds[0]) \
                    and np.all(shell.bounds[1] <= other.bounds[1]) and other.contains(shell.vertices[:1]).all():
                cavity_of[a] = b
                break
    return cavity_of


def _groups(gaps: np.ndarray) -> np.ndarray:
    """``(S,)`` the connected group of each shell, shells within :data:`TOUCH` of each other joined."""
    from scipy.sparse.csgraph import connected_components

    return connected_components(gaps <= TOUCH, directed=False)[1]


def _subtract(solid: trimesh.Trimesh, cavities: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """``solid`` less its ``cavities`` (manifold3d's boolean difference)."""
    import trimesh

    return trimesh.boolean.difference([solid, *cavities], engine="manifold") if cavities else solid


def _with_cavities(mesh: trimesh.Trimesh, labels: np.ndarray, cavities: np.ndarray) -> trimesh.Trimesh:
    """``mesh`` with the shells ``cavities`` (labels) wound to face into the cavity (in place)."""
    import trimesh

    faces = mesh.faces.copy()
    for k in cavities:
        mine = labels == k
        if trimesh.Trimesh(mesh.vertices, faces[mine], process=False).volume > 0:
            faces[mine] = faces[mine][:, ::-1]
    mesh.faces = faces
    return mesh

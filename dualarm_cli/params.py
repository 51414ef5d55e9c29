"""The defaults of every tolerance and build parameter, one frozen dataclass per concern.

Every parameter a build uses is recorded in the database it produced (see
:func:`dualarm_cli.db.hdf5.write_database`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class MeshParams:
    """Validation of input meshes (metres)."""

    min_extent: float = 0.005          # a part smaller than 5 mm is probably in the wrong units
    max_object_extent: float = 2.0     # an object larger than 2 m is probably in millimetres
    max_environment_extent: float = 10.0  # a fixture or a whole cell may be larger than a part
    default_density: float = 2700.0    # kg/m^3 (aluminium) when --mass is not given


def as_attrs(params: object, prefix: str) -> dict:
    """A dataclass of parameters as flat ``prefix.name -> value`` attributes for HDF5."""
    return {f"{prefix}.{k}": v for k, v in asdict(params).items()}


@dataclass(frozen=True)
class ClusterParams:
    """Region growing of planar clusters (see docs/clustering.md)."""


@dataclass(frozen=True)
class PlaceParams:
    """The online placement planner (see docs/placement.md). Metres, radians."""

    friction: float = 0.5              # Coulomb coefficient at every contact
    friction_edges: int = 8            # generators of each linearised friction cone
    contact_tolerance: float = 0.001   # a point within this of a surface touches it
    placement_gap: float = 0.0001      # clearance left between touching planes (FCL sees no overlap)
    max_support_tilt: float = 1.0472   # 60 deg: steeper environment clusters are walls, not supports
    parallel_angle: float = 0.35       # ~20 deg: planes closer than this are not a second contact
    rotations: int = 8                 # rotations about the support normal, from the aligned one
    positions: int = 5                 # the point's projection plus a ring of positions-1 around it
    position_spread: float = 0.01      # radius of that ring
    min_robustness: float = 1e-4       # equilibrium LP margin below which a rest counts as marginal
    force_cap: float = 4.0             # total normal force bound of the LP, in weights
    duplicate_distance: float = 0.002  # poses closer than this and ...
    duplicate_angle: float = 0.035     # ... this (2 deg) are one placement
    coplanar_angle: float = 0.01       # hull facet and cluster planes closer than this are one plane

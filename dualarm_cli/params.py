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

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
class IKParams:
    """Batched inverse kinematics (see docs/robot.md). Tolerances: metres and radians."""

    tol_position: float = 1e-4      # planning: at most 1e-4 m between target and reached tool origin
    tol_rotation: float = 1e-3      # planning: at most 1e-3 rad between target and reached tool rotation
    max_iterations: int = 100       # damped least-squares steps per seed
    restarts: int = 20              # random seeds tried after the first one fails (bench/ik.py: 100)
    error_damping: float = 0.1      # Levenberg-Marquardt damping per unit of squared error (Sugihara 2011)
    damping: float = 1e-6           # constant damping added to it
    max_step: float = 0.6           # rad, largest joint change of one step
    stall_ratio: float = 0.5        # restart a seed whose error shrinks less than this over 10 steps
    chunk: int = 512                # targets per batch handed to one worker (fixes the results' bytes)

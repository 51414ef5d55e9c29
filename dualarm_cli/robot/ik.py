"""Batched inverse kinematics of one arm: many target tool poses solved at once.

:func:`solve_ik` runs Levenberg-Marquardt (damped least squares with the error-dependent
damping of Sugihara 2011) on every target of a batch, joint limits clamped at each step;
a seed that stalls or runs out of steps is replaced by the next of its random seeds.
Targets whose wrist (the last joint's origin, fixed by the tool pose) lies beyond the arm's
reach from the shoulder are rejected before any step.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..params import IKParams
from .kinematics import Chain


def load_kernel():
    """``solve_batch`` of :mod:`._ik_kernel`: compiled ahead of time (:mod:`.aot`) when that module was built from
    the present source, else numba's just-in-time kernel (same bytes; the JIT costs ~0.5 s CPU of start-up)."""
    from . import aot

    try:
        from . import _ik_aot
    except ImportError:
        _ik_aot = None
    if _ik_aot is not None and _ik_aot.source_hash() == aot.source_hash():
        return _ik_aot.solve_batch
    from ._ik_kernel import solve_batch

    return solve_batch


solve_batch = load_kernel()


@dataclass(frozen=True)
class IKResult:
    """Solutions of N targets.

    ``ok`` (N,) bool: converged within tolerance; ``q`` (N, n) rad: the solution where ``ok``
    (the last iterate otherwise); ``position_error`` (N,) m and ``rotation_error`` (N,) rad of
    ``q``; ``out_of_reach`` (N,) bool: rejected before iterating; ``seeds`` (N,) int: seeds tried.
    """

    ok: np.ndarray
    q: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray
    out_of_reach: np.ndarray
    seeds: np.ndarray

    @classmethod
    def concatenate(cls, parts: list[IKResult]) -> IKResult:
        """The results of consecutive batches as one."""
        return cls(*(np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)))


def out_of_reach(chain: Chain, T_world_tool: np.ndarray) -> np.ndarray:
    """(N,) bool: targets that put the last joint's origin farther from the shoulder than the arm reaches."""
    last = T_world_tool[:, :3, 3] - T_world_tool[:, :3, :3] @ (chain.R_tool.T @ chain.p_tool)
    return np.linalg.norm(last - chain.shoulder, axis=1) > chain.reach


def solve_ik(chain: Chain, T_world_tool: np.ndarray, params: IKParams = IKParams(), seed: int = 0,
             q_first: np.ndarray | None = None, index0: int = 0) -> IKResult:
    """Solve ``T_world_tool`` (N, 4, 4) for joint values (rad); deterministic for a given ``seed``.

    Target ``k`` first starts from ``q_first[k]`` ((N, n); default the middle of the joint
    ranges), then from up to ``params.restarts`` random seeds uniform within the limits. The
    random seeds are a function of ``(seed, index0 + k, restart)`` alone, so a target's result
    does not depend on the other targets of the batch: pass ``index0`` when solving a slice.
    """
    T_world_tool = np.asarray(T_world_tool, dtype=float).reshape(-1, 4, 4)
    N = T_world_tool.shape[0]
    lo, hi = _finite_limits(chain)
    if q_first is None:
        q_first = np.tile(0.5 * (lo + hi), (N, 1))
    # a writable C-contiguous copy always: a read-only view (broadcast_to) would be another numba
    # specialisation, compiled or loaded from the cache once more (0.3-0.5 s of start-up)
    q_first = np.array(np.broadcast_to(np.asarray(q_first, dtype=float), (N, chain.n)), order="C")
    far = out_of_reach(chain, T_world_tool)
    q, ok, pos_err, rot_err, used = solve_batch(
        chain.R0, chain.p0, chain.axis, chain.B, chain.C, chain.R_tool, chain.p_tool, chain.lower, chain.upper,
        lo, hi, np.ascontiguousarray(T_world_tool[:, :3, :3]), np.ascontiguousarray(T_world_tool[:, :3, 3]),
        q_first, far, np.uint64(seed % 2**64), int(index0), int(params.restarts),
        params.tol_position, params.tol_rotation, params.max_iterations, params.error_damping, params.damping,
        params.max_step, params.stall_ratio)
    return IKResult(ok=ok, q=q, position_error=pos_err, rotation_error=rot_err, out_of_reach=far, seeds=used)


def _finite_limits(chain: Chain) -> tuple[np.ndarray, np.ndarray]:
    """Joint limits with unlimited joints sampled over one turn."""
    return np.maximum(chain.lower, -np.pi), np.minimum(chain.upper, np.pi)

"""Batched inverse kinematics of one arm: many target tool poses solved at once.

:func:`solve_ik` runs Levenberg-Marquardt (damped least squares with the error-dependent
damping of Sugihara 2011) on every target of a batch, joint limits clamped at each step;
a seed that stalls or runs out of steps is replaced by the next of its random seeds.
Targets farther from the shoulder than the arm's reach are rejected before any step.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..params import IKParams
from ._ik_kernel import solve_batch
from .kinematics import Chain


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
    """(N,) bool: targets whose tool origin lies farther from the shoulder than the arm reaches."""
    return np.linalg.norm(T_world_tool[:, :3, 3] - chain.shoulder, axis=1) > chain.reach


def random_seeds(chain: Chain, n_targets: int, params: IKParams, seed: int | np.random.SeedSequence) -> np.ndarray:
    """Seeds ``(N, 1 + restarts, n)``: first the middle of the joint range, then uniform random within limits."""
    rng = np.random.default_rng(seed)
    lo, hi = _finite_limits(chain)
    seeds = rng.uniform(lo, hi, (n_targets, 1 + params.restarts, chain.n))
    seeds[:, 0] = 0.5 * (lo + hi)
    return seeds


def solve_ik(chain: Chain, T_world_tool: np.ndarray, params: IKParams = IKParams(),
             seed: int | np.random.SeedSequence = 0, seeds: np.ndarray | None = None) -> IKResult:
    """Solve ``T_world_tool`` (N, 4, 4) for joint values; deterministic for a given ``seed``.

    ``seeds`` (N, S, n) overrides the random seeds (:func:`random_seeds`); target ``k`` tries
    ``seeds[k, 0]``, then ``seeds[k, 1]``, ... Each target's result depends only on its own
    pose and seeds, not on the rest of the batch.
    """
    T_world_tool = np.asarray(T_world_tool, dtype=float).reshape(-1, 4, 4)
    N = T_world_tool.shape[0]
    if seeds is None:
        seeds = random_seeds(chain, N, params, seed)
    far = out_of_reach(chain, T_world_tool)
    q, ok, pos_err, rot_err, used = solve_batch(
        chain.R0, chain.p0, chain.axis, chain.B, chain.C, chain.R_tool, chain.p_tool, chain.lower, chain.upper,
        np.ascontiguousarray(T_world_tool[:, :3, :3]), np.ascontiguousarray(T_world_tool[:, :3, 3]),
        np.ascontiguousarray(seeds, dtype=float), far, params.tol_position, params.tol_rotation,
        params.max_iterations, params.error_damping, params.damping, params.max_step, params.stall_ratio)
    return IKResult(ok=ok, q=q, position_error=pos_err, rotation_error=rot_err, out_of_reach=far, seeds=used)


def _finite_limits(chain: Chain) -> tuple[np.ndarray, np.ndarray]:
    """Joint limits with unlimited joints sampled over one turn."""
    return np.maximum(chain.lower, -np.pi), np.minimum(chain.upper, np.pi)

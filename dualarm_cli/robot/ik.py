"""Batched inverse kinematics of one arm: many target tool poses solved at once.

:func:`solve_ik` runs Levenberg-Marquardt (damped least squares with the error-dependent
damping of Sugihara 2011) on every target of a batch, joint limits clamped at each step;
a seed that stalls or runs out of steps is replaced by the next of its random seeds.
Targets farther from the shoulder than the arm's reach are rejected before any step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import IKParams
from .kinematics import Chain, fk_jacobian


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
    lo, hi = chain.lower, chain.upper
    q = seeds[:, 0].copy()
    far = out_of_reach(chain, T_world_tool)
    ok = np.zeros(N, bool)
    pos_err = np.full(N, np.inf)
    rot_err = np.full(N, np.inf)
    used = np.ones(N, np.int64)
    steps = np.zeros(N, np.int64)
    checkpoint = np.full(N, np.inf)
    active = np.flatnonzero(~far)
    R_t, p_t = T_world_tool[:, :3, :3], T_world_tool[:, :3, 3]
    eye6 = np.eye(6)
    while active.size:
        R, p, J = fk_jacobian(chain, q[active])
        e = np.empty((active.size, 6))
        e[:, :3] = p_t[active] - p
        e[:, 3:] = _log_rotation(R_t[active] @ R.transpose(0, 2, 1))
        pe, re = np.linalg.norm(e[:, :3], axis=1), np.linalg.norm(e[:, 3:], axis=1)
        pos_err[active], rot_err[active] = pe, re
        done = (pe <= params.tol_position) & (re <= params.tol_rotation)
        ok[active[done]] = True
        keep = ~done
        active, e, J = active[keep], e[keep], J[keep]
        if not active.size:
            break
        E = 0.5 * np.einsum("ni,ni->n", e, e)
        A = J @ J.transpose(0, 2, 1) + (E + params.damping)[:, None, None] * eye6
        dq = (J.transpose(0, 2, 1) @ np.linalg.solve(A, e[:, :, None]))[:, :, 0]
        big = np.abs(dq).max(axis=1)
        dq *= np.minimum(1.0, params.max_step / np.maximum(big, 1e-300))[:, None]
        q[active] = np.clip(q[active] + dq, lo, hi)
        steps[active] += 1
        # every 10 steps, a seed whose error has not shrunk enough is given up
        check = steps[active] % 10 == 0
        stalled = np.zeros(active.size, bool)
        idx = active[check]
        stalled[check] = E[check] > params.stall_ratio * checkpoint[idx]
        checkpoint[idx] = E[check]
        stalled |= steps[active] >= params.max_iterations
        if stalled.any():
            restart = active[stalled]
            more = used[restart] < seeds.shape[1]
            again, dead = restart[more], restart[~more]
            q[again] = seeds[again, used[again]]
            used[again] += 1
            steps[again] = 0
            checkpoint[again] = np.inf
            active = np.setdiff1d(active, dead, assume_unique=True)
    return IKResult(ok=ok, q=q, position_error=pos_err, rotation_error=rot_err, out_of_reach=far, seeds=used)


def _log_rotation(R: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(N, 3)`` (axis times angle, rad) of rotation matrices ``(N, 3, 3)``."""
    v = 0.5 * np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    sin = np.linalg.norm(v, axis=1)
    cos = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    angle = np.arctan2(sin, cos)
    scale = np.where(sin > 1e-12, angle / np.maximum(sin, 1e-300), 1.0)
    return v * scale[:, None]


def _finite_limits(chain: Chain) -> tuple[np.ndarray, np.ndarray]:
    """Joint limits with unlimited joints sampled over one turn."""
    return np.maximum(chain.lower, -np.pi), np.minimum(chain.upper, np.pi)

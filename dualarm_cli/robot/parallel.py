"""Parallel IK: a process pool whose workers hold the arms' kinematic chains and solve chunks of targets.

Targets are cut into chunks of ``IKParams.chunk``. A target's random seeds depend only on
the seed and its index in the whole batch (see :func:`~dualarm_cli.robot.ik.solve_ik`), so the
results are the same bytes with 1 worker (solved in this process) or many, and equal to one
:func:`~dualarm_cli.robot.ik.solve_ik` call on the whole batch.
"""

from __future__ import annotations

import multiprocessing
import os
import weakref

import numpy as np

from ..io.robotfile import RobotSpec
from ..params import IKParams
from .ik import IKResult, solve_ik
from .kinematics import Chain
from .model import load_robot

_worker_chains: dict[str, Chain] = {}


def _chains(spec: RobotSpec) -> dict[str, Chain]:
    return {side: arm.chain for side, arm in load_robot(spec).arms.items()}


def _init_worker(chains: dict[str, Chain]) -> None:
    _worker_chains.clear()
    _worker_chains.update(chains)


def _solve_chunk(job: tuple, chains: dict[str, Chain] | None = None) -> IKResult:
    side, T_world_tool, q_first, params, seed, index0 = job
    chain = (chains or _worker_chains)[side]
    return solve_ik(chain, T_world_tool, params, seed, q_first, index0)


class ParallelIK:
    """Batched IK of a robot's arms over ``workers`` processes (default: the number of cores).

    The pool starts once and is reused by every :meth:`solve`; :meth:`close` (or leaving a
    ``with`` block, or the interpreter's exit) shuts it down. ``robot``: the already loaded
    :class:`~dualarm_cli.robot.model.Robot` of ``spec``, whose chains it uses (else it loads
    the robot); forked workers inherit the chains, so no process loads the robot twice.
    """

    def __init__(self, spec: RobotSpec, workers: int | None = None, robot=None):
        self.spec = spec
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        # this process solves when workers == 1
        self._chains = _chains(spec) if robot is None else {side: arm.chain for side, arm in robot.arms.items()}
        # compile the kernel (or load it from numba's cache) before forking, once for all workers
        solve_ik(self._chains["right"], np.eye(4)[None], IKParams(restarts=0, max_iterations=1))
        self._pool = None
        if self.workers > 1:
            ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
            self._pool = ctx.Pool(self.workers, initializer=_init_worker, initargs=(self._chains,))
            self._finalizer = weakref.finalize(self, _shutdown, self._pool)

    def solve(self, side: str, T_world_tool: np.ndarray, params: IKParams = IKParams(), seed: int = 0,
              q_first: np.ndarray | None = None) -> IKResult:
        """Solve the ``side`` arm for targets ``T_world_tool`` (N, 4, 4); as :func:`~dualarm_cli.robot.ik.solve_ik`."""
        T_world_tool = np.asarray(T_world_tool, dtype=float).reshape(-1, 4, 4)
        if side not in self._chains:
            raise ValueError(f"side must be one of {sorted(self._chains)}, got {side!r}")
        if q_first is not None:
            q_first = np.broadcast_to(np.asarray(q_first, dtype=float), (len(T_world_tool), self._chains[side].n))
        starts = range(0, max(len(T_world_tool), 1), params.chunk)
        jobs = [(side, T_world_tool[i:i + params.chunk], None if q_first is None else q_first[i:i + params.chunk],
                 params, seed, i) for i in starts]
        if self._pool is None:
            parts = [_solve_chunk(job, self._chains) for job in jobs]
        else:
            parts = self._pool.map(_solve_chunk, jobs, chunksize=1)
        return IKResult.concatenate(parts)

    def close(self) -> None:
        """Stop the worker processes (idempotent)."""
        if self._pool is not None:
            self._finalizer()
            self._pool = None

    def __enter__(self) -> ParallelIK:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _shutdown(pool) -> None:
    pool.close()
    pool.join()

"""The record of the regrasp set DP as the database stores it (computed by planning/regrasp_set.py).

Bit tables are ``numpy.packbits(..., axis=1, bitorder="little")`` rows: bit ``j`` of row
``i`` is ``table[i, j // 8] >> (j % 8) & 1``; :func:`unpack_bits` undoes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def pack_bits(table: np.ndarray) -> np.ndarray:
    """A bool table ``(R, C)`` as uint8 rows ``(R, ceil(C / 8))``, little bit order."""
    return np.packbits(np.asarray(table, dtype=bool), axis=1, bitorder="little")


def unpack_bits(packed: np.ndarray, columns: int) -> np.ndarray:
    """The bool table ``(R, columns)`` of :func:`pack_bits`."""
    return np.unpackbits(packed, axis=1, count=columns, bitorder="little").astype(bool)


@dataclass(frozen=True)
class Reachability:
    """Which grasps of one hand have a collision-free IK solution at each handover pose (CSR).

    At handover pose ``m`` the reachable grasps are ``grasp[indptr[m]:indptr[m + 1]]``
    (indices into that hand's grasp set, ascending) with arm joint values
    ``q[indptr[m]:indptr[m + 1]]`` ``(K, n_arm)`` rad. ``indptr`` ``(M + 1,)`` int64.
    """

    indptr: np.ndarray
    grasp: np.ndarray
    q: np.ndarray

    def at(self, pose: int) -> tuple[np.ndarray, np.ndarray]:
        """Reachable grasp indices ``(K,)`` and their joint values ``(K, n_arm)`` at handover pose ``pose``."""
        s = slice(int(self.indptr[pose]), int(self.indptr[pose + 1]))
        return self.grasp[s], self.q[s]

    @property
    def count(self) -> int:
        return int(len(self.grasp))


@dataclass(frozen=True)
class RegraspSet:
    """DP: handover poses with their reachability, rest poses, and the hand-pair table.

    - ``T_world_object`` ``(M, 4, 4)``: handover poses of the object in the world.
    - ``reach[side]``: :class:`Reachability` of each hand's grasps at those poses (the other
      arm at its home posture).
    - ``hands_free`` ``(N_r, ceil(N_l / 8))`` uint8 bits: right grasp ``i`` and left grasp
      ``j`` leave the two hands free of each other (independent of the pose).
    - ``T_plane_object`` ``(K, 4, 4)``: stable rests on a horizontal plane at z = 0;
      ``rest_margin`` ``(K,)`` m: distance from the centre of mass's projection to the
      nearest edge of the support polygon.
    - ``rest_free[side]`` ``(K, ceil(N / 8))`` uint8 bits: grasp ``i`` of that hand keeps the
      hand above the plane (z >= 0) while the object rests in rest ``k``.
    """

    T_world_object: np.ndarray
    reach: dict[str, Reachability]
    hands_free: np.ndarray
    n_left: int
    T_plane_object: np.ndarray
    rest_margin: np.ndarray
    rest_free: dict[str, np.ndarray]

    def pairs_free(self) -> np.ndarray:
        """The hand-pair table as bools ``(N_r, N_l)``."""
        return unpack_bits(self.hands_free, self.n_left)

"""The tracked base's non-holonomic constraint: no sideways velocity in the base frame.

A tracked (or differential-drive) base modelled by planar joints (x, y, yaw) in the world
frame cannot slip sideways: with θ the yaw,

    −sin θ · ẋ + cos θ · ẏ = 0.                                         (constraint row)

It is always satisfiable, so instead of spending a priority level on it the controller can
eliminate it exactly by a change of variables (:meth:`PlanarBaseTask.reduce_matrix`): the
base's (ẋ, ẏ) become one forward speed v with (ẋ, ẏ) = v (cos θ, sin θ), so q̇ = T u with
u ∈ Rⁿ⁻¹. Rows M q̇ become (M T) u; the velocity box on (ẋ, ẏ) becomes an interval on v
(:meth:`PlanarBaseTask.reduce_box`); :meth:`PlanarBaseTask.expand` maps u back to q̇. The
result is the same as the constraint row held at the top of the hierarchy, one QP cheaper.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from vendemmia.tasks.rows import EqualityRows
from vendemmia.validation import FloatArray


@nb.njit(cache=True, nogil=True)
def reduce_columns_into(
    matrix: FloatArray, kept: np.ndarray, x_index: int, y_index: int, forward_index: int,
    yaw: float, out: FloatArray,
) -> None:
    """Write M T (rows on u, m×(n−1)) for rows M on q̇ (m×n) into ``out``."""
    c, s = math.cos(yaw), math.sin(yaw)
    for r in range(matrix.shape[0]):
        for a in range(kept.shape[0]):
            out[r, a] = matrix[r, kept[a]]
        out[r, forward_index] = c * matrix[r, x_index] + s * matrix[r, y_index]


@nb.njit(cache=True, nogil=True)
def reduce_box_into(
    lower: FloatArray, upper: FloatArray, kept: np.ndarray, x_index: int, y_index: int,
    forward_index: int, yaw: float, out_lower: FloatArray, out_upper: FloatArray,
) -> None:
    """Write the box on u equivalent to ``lower ≤ q̇ ≤ upper`` for q̇ = T u (it contains 0
    when the box on q̇ does)."""
    for a in range(kept.shape[0]):
        out_lower[a] = lower[kept[a]]
        out_upper[a] = upper[kept[a]]
    v_lo, v_hi = -math.inf, math.inf
    for coefficient, lo, hi in (
        (math.cos(yaw), lower[x_index], upper[x_index]),
        (math.sin(yaw), lower[y_index], upper[y_index]),
    ):
        if abs(coefficient) > 1e-12:
            first, second = lo / coefficient, hi / coefficient
            if coefficient < 0:
                first, second = second, first
            v_lo, v_hi = max(v_lo, first), min(v_hi, second)
    out_lower[forward_index] = v_lo
    out_upper[forward_index] = v_hi


@nb.njit(cache=True, nogil=True)
def expand_into(
    u: FloatArray, kept: np.ndarray, x_index: int, y_index: int, forward_index: int,
    yaw: float, out: FloatArray,
) -> None:
    """Write q̇ = T u into ``out`` (n,)."""
    for a in range(kept.shape[0]):
        out[kept[a]] = u[a]
    v = u[forward_index]
    out[x_index] = v * math.cos(yaw)
    out[y_index] = v * math.sin(yaw)


class PlanarBaseTask:
    """No lateral velocity of a planar base.

    Args:
        n: number of controlled joints.
        x_index, y_index, yaw_index: positions of the base's x, y and yaw joints in ``q``.
    """

    def __init__(self, n: int, x_index: int, y_index: int, yaw_index: int) -> None:
        self.n = n
        self.x_index, self.y_index, self.yaw_index = x_index, y_index, yaw_index
        self._row = np.zeros((1, n))
        self._target = np.zeros(1)
        #: Columns of q̇ kept in the reduced variable u (all but ẏ); ẋ's slot holds v.
        self.kept = np.array([j for j in range(n) if j != y_index], dtype=np.int64)
        self.forward_index = int(np.flatnonzero(self.kept == x_index)[0])

    def rows(self, q: FloatArray) -> EqualityRows:
        """The single row [−sin θ, cos θ] on (ẋ, ẏ) for the current yaw θ = q[yaw_index]."""
        yaw = float(q[self.yaw_index])
        row = self._row.copy()
        row[0, self.x_index] = -math.sin(yaw)
        row[0, self.y_index] = math.cos(yaw)
        return EqualityRows(row, self._target.copy())

    def reduce_matrix(self, matrix: FloatArray, yaw: float) -> FloatArray:
        """M T: rows on q̇ (m×n) as rows on u (m×(n−1))."""
        matrix = np.asarray(matrix, dtype=np.float64)
        out = np.empty((matrix.shape[0], self.n - 1))
        reduce_columns_into(
            matrix, self.kept, self.x_index, self.y_index, self.forward_index, yaw, out
        )
        return out

    def reduce_box(
        self, lower: FloatArray, upper: FloatArray, yaw: float
    ) -> tuple[FloatArray, FloatArray]:
        """The box on u equivalent to ``lower ≤ q̇ ≤ upper`` for q̇ = T u (it contains 0)."""
        lo, hi = np.empty(self.n - 1), np.empty(self.n - 1)
        reduce_box_into(
            np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64),
            self.kept, self.x_index, self.y_index, self.forward_index, yaw, lo, hi,
        )
        return lo, hi

    def expand(self, u: FloatArray, yaw: float) -> FloatArray:
        """q̇ = T u."""
        qdot = np.empty(self.n)
        expand_into(
            np.asarray(u, dtype=np.float64), self.kept, self.x_index, self.y_index,
            self.forward_index, yaw, qdot,
        )
        return qdot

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

import numpy as np

from vendemmia.tasks.rows import EqualityRows
from vendemmia.validation import FloatArray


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
        self.kept = np.array([j for j in range(n) if j != y_index])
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
        reduced = matrix[:, self.kept]
        reduced[:, self.forward_index] = (
            math.cos(yaw) * matrix[:, self.x_index] + math.sin(yaw) * matrix[:, self.y_index]
        )
        return reduced

    def reduce_box(
        self, lower: FloatArray, upper: FloatArray, yaw: float
    ) -> tuple[FloatArray, FloatArray]:
        """The box on u equivalent to ``lower ≤ q̇ ≤ upper`` for q̇ = T u (it contains 0)."""
        lo = lower[self.kept]
        hi = upper[self.kept]
        v_lo, v_hi = -math.inf, math.inf
        for coefficient, a, b in (
            (math.cos(yaw), lower[self.x_index], upper[self.x_index]),
            (math.sin(yaw), lower[self.y_index], upper[self.y_index]),
        ):
            if abs(coefficient) > 1e-12:
                first, second = a / coefficient, b / coefficient
                if coefficient < 0:
                    first, second = second, first
                v_lo, v_hi = max(v_lo, first), min(v_hi, second)
        lo[self.forward_index] = v_lo
        hi[self.forward_index] = v_hi
        return lo, hi

    def expand(self, u: FloatArray, yaw: float) -> FloatArray:
        """q̇ = T u."""
        qdot = np.empty(self.n)
        qdot[self.kept] = u
        v = u[self.forward_index]
        qdot[self.x_index] = v * math.cos(yaw)
        qdot[self.y_index] = v * math.sin(yaw)
        return qdot

"""The tracked base's non-holonomic constraint: no sideways velocity in the base frame.

A tracked (or differential-drive) base modelled by planar joints (x, y, yaw) in the world
frame cannot slip sideways: with θ the yaw,

    −sin θ · ẋ + cos θ · ẏ = 0.

It is one equality row placed at the top of the hierarchy, with the joint limits.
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

    def rows(self, q: FloatArray) -> EqualityRows:
        """The single row [−sin θ, cos θ] on (ẋ, ẏ) for the current yaw θ = q[yaw_index]."""
        yaw = float(q[self.yaw_index])
        row = self._row.copy()
        row[0, self.x_index] = -math.sin(yaw)
        row[0, self.y_index] = math.cos(yaw)
        return EqualityRows(row, self._target.copy())

"""Redundancy task: pull the joints toward a nominal posture, keep unbounded joints still.

For joints with a bounded range, q̇ = k (q_nom − q); for unbounded joints (a mobile base's
x, y, yaw) q̇ = 0, so the base moves only when a higher-priority task needs it. Placed at the
bottom of the hierarchy it acts only in the null space of the tasks above.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.robot.kinematics import JointLimits
from vendemmia.tasks.rows import EqualityRows
from vendemmia.validation import FloatArray, as_positive, as_vector


@nb.njit(cache=True, nogil=True)
def posture_target_into(
    q: FloatArray, nominal: FloatArray, bounded: np.ndarray, gain: float, out: FloatArray
) -> None:
    """Write ``k (q_nom − q)`` for bounded joints and 0 for unbounded ones into ``out``."""
    for j in range(q.shape[0]):
        out[j] = gain * (nominal[j] - q[j]) if bounded[j] else 0.0


class PostureTask:
    """Joint-space posture rows ``I q̇ = k (q_nom − q)`` (rad/s or m/s).

    Args:
        nominal: the posture q_nom (rad or m), one value per controlled joint.
        limits: joint limits; joints with an infinite position range are held still instead.
        gain: k (1/s).
    """

    def __init__(self, nominal: ArrayLike, limits: JointLimits, gain: float = 1.0) -> None:
        self.nominal = as_vector("nominal", nominal, len(limits.position_lower)).copy()
        self.gain = as_positive("gain", gain)
        self.bounded = np.isfinite(limits.position_lower) & np.isfinite(limits.position_upper)
        """Joints with a finite position range (the others are held still)."""
        n = len(self.nominal)
        self._matrix = np.eye(n)

    def rows(self, q: FloatArray) -> EqualityRows:
        """The n rows for the current joint positions ``q``."""
        target = np.empty(len(self.nominal))
        posture_target_into(
            np.asarray(q, dtype=np.float64), self.nominal, self.bounded, self.gain, target
        )
        return EqualityRows(self._matrix, target)

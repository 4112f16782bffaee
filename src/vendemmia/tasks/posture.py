"""Redundancy task: pull the joints toward a nominal posture, the mobile base toward home.

q̇ = k (q_nom − q) for every joint: for the joints with a bounded range q_nom is the working
posture; for the unbounded ones (a mobile base's x, y, yaw) it is the base's home pose, so a
base that higher-priority tasks moved (an arm reaching across the body) drives back when
they no longer need it, instead of drifting from task to task. ``home_unbounded=False`` holds
the unbounded joints still instead (q̇ = 0: the base moves only when a task above needs it).
Placed at the bottom of the hierarchy it acts only in the null space of the tasks above.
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
    q: FloatArray, nominal: FloatArray, pulled: np.ndarray, gain: float, out: FloatArray
) -> None:
    """Write ``k (q_nom − q)`` for the pulled joints and 0 for the others into ``out``."""
    for j in range(q.shape[0]):
        out[j] = gain * (nominal[j] - q[j]) if pulled[j] else 0.0


class PostureTask:
    """Joint-space posture rows ``I q̇ = k (q_nom − q)`` (rad/s or m/s).

    Args:
        nominal: the posture q_nom (rad or m), one value per controlled joint; for joints with
            an infinite position range (a mobile base), its home pose.
        limits: joint limits (which joints have a finite range).
        gain: k (1/s).
        home_unbounded: pull the unbounded joints home too (default); False holds them still.
    """

    def __init__(self, nominal: ArrayLike, limits: JointLimits, gain: float = 1.0,
                 home_unbounded: bool = True) -> None:
        self.nominal = as_vector("nominal", nominal, len(limits.position_lower)).copy()
        self.gain = as_positive("gain", gain)
        bounded = np.isfinite(limits.position_lower) & np.isfinite(limits.position_upper)
        self.pulled = np.ones_like(bounded) if home_unbounded else bounded
        """The joints pulled toward ``nominal`` (the others are held still)."""
        n = len(self.nominal)
        self._matrix = np.eye(n)

    def rows(self, q: FloatArray) -> EqualityRows:
        """The n rows for the current joint positions ``q``."""
        target = np.empty(len(self.nominal))
        posture_target_into(
            np.asarray(q, dtype=np.float64), self.nominal, self.pulled, self.gain, target
        )
        return EqualityRows(self._matrix, target)

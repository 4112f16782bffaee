"""Primary task: joint position limits by control barrier functions, with velocity limits.

Paper Eq. 9–12. With h_i = q_i − q_min,i ≥ 0 and h̄_i = q_max,i − q_i ≥ 0, the CBF condition
with a linear class-K function gives

    −φ (q − q_min) ≤ q̇ ≤ φ (q_max − q)                              (Eq. 11)

which is intersected with the velocity limits q̇_min ≤ q̇ ≤ q̇_max (Eq. 3, 12). The velocity
limits are physical and never relaxed; when the CBF band does not fit inside them — only when
a joint starts outside its position range — the CBF bound is moved to the nearest velocity
limit, and that move is reported as the primary task's slack. The resulting box is always
consistent (lower ≤ upper) and brings an out-of-range joint back inside at a speed within its
limit. In discrete time, φ·Ts < 1 guarantees that integrating q̇ over one period Ts never
crosses a limit: q_max − q_{k+1} ≥ (1 − φ Ts)(q_max − q_k).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import ConfigurationError
from vendemmia.robot.kinematics import JointLimits
from vendemmia.tasks.rows import VelocityBox
from vendemmia.validation import FloatArray, as_positive, as_vector


@nb.njit(cache=True, nogil=True)
def cbf_box_into(
    q: FloatArray,
    position_lower: FloatArray,
    position_upper: FloatArray,
    velocity_lower: FloatArray,
    velocity_upper: FloatArray,
    gain: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    relaxation: FloatArray,
) -> None:
    """Write the box of Eq. 11–12 for joint positions ``q`` into ``lower`` and ``upper``
    (rad/s or m/s), and into ``relaxation`` how far each CBF bound had to move to fit inside
    the velocity limits. ``q`` must be finite: an unbounded joint then gives ±inf, never NaN.
    """
    for j in range(q.shape[0]):
        vel_lo = velocity_lower[j]
        vel_hi = velocity_upper[j]
        cbf_lo = -gain[j] * (q[j] - position_lower[j])
        cbf_hi = gain[j] * (position_upper[j] - q[j])
        lower[j] = min(max(cbf_lo, vel_lo), vel_hi)
        upper[j] = min(max(cbf_hi, vel_lo), vel_hi)
        relaxation[j] = max(0.0, vel_lo - cbf_hi) + max(0.0, cbf_lo - vel_hi)


class JointLimitsTask:
    """CBF joint-position limits intersected with joint-velocity limits (Eq. 12).

    Args:
        limits: position and velocity limits of the controlled joints.
        dt: control period Ts (s).
        gain: the CBF gain φ (1/s), a scalar or one per joint; φ·Ts must be < 1.
    """

    def __init__(self, limits: JointLimits, dt: float, gain: float | ArrayLike = 10.0) -> None:
        self.limits = limits
        n = len(limits.position_lower)
        self.dt = as_positive("dt", dt)
        phi = np.broadcast_to(np.asarray(gain, dtype=float), (n,)).copy()
        as_vector("gain", phi, n)
        if (phi <= 0).any() or (phi * self.dt >= 1.0).any():
            raise ConfigurationError(
                f"gain: the CBF gain φ must satisfy 0 < φ·Ts < 1 (Ts = {self.dt} s)"
            )
        if (limits.velocity_lower >= 0).any() or (limits.velocity_upper <= 0).any():
            raise ConfigurationError("limits: velocity limits must bracket zero")
        if (limits.position_lower >= limits.position_upper).any():
            raise ConfigurationError("limits: position_lower must be < position_upper")
        self.gain = phi

    def box(self, q: FloatArray) -> VelocityBox:
        """The velocity box for the current joint positions ``q`` (rad or m)."""
        lim = self.limits
        n = len(lim.position_lower)
        lower, upper, relaxation = np.empty(n), np.empty(n), np.empty(n)
        cbf_box_into(
            np.asarray(q, dtype=np.float64),
            lim.position_lower,
            lim.position_upper,
            lim.velocity_lower,
            lim.velocity_upper,
            self.gain,
            lower,
            upper,
            relaxation,
        )
        return VelocityBox(lower, upper, relaxation)

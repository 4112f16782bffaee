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

The barrier is put at soft limits a margin inside the rated ones, as a real arm's controller
does (a TIAGo arm's soft limits sit 0.02 rad inside its hard ones): at a limit a velocity
servo yields to a steady external torque τ by τ / (k_v φ) (no integral action), and an
operator pushing or a link pressed against a cane then holds the joint beyond the barrier;
the margin keeps that yield inside the rated range.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import ConfigurationError
from vendemmia.robot.kinematics import JointLimits
from vendemmia.tasks.rows import VelocityBox
from vendemmia.validation import FloatArray, as_positive, as_vector, real_array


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


def _soft_limits(limits: JointLimits, margin: float | ArrayLike) -> JointLimits:
    """``limits`` with each bounded position limit moved ``margin`` inside."""
    n = len(limits.position_lower)
    value = real_array("margin", margin)
    inset = as_vector("margin", np.full(n, float(value)) if value.ndim == 0 else value, n)
    span = limits.position_upper - limits.position_lower
    if (inset < 0).any() or (2.0 * inset >= span).any():
        raise ConfigurationError("margin: must be ≥ 0 and less than half of each joint's "
                                 "position range")
    return limits._replace(position_lower=limits.position_lower + inset,
                           position_upper=limits.position_upper - inset)


class JointLimitsTask:
    """CBF joint-position limits intersected with joint-velocity limits (Eq. 12).

    Args:
        limits: the rated position and velocity limits of the controlled joints.
        dt: control period Ts (s).
        gain: the CBF gain φ (1/s), a scalar or one per joint; φ·Ts must be < 1.
        margin: how far inside the rated position limits the barrier sits (rad or m), a
            scalar or one per joint; ≥ 0 and less than half of each bounded range.

    Attributes:
        rated: ``limits`` as given.
        limits: the limits the barrier keeps: the rated ones, positions moved ``margin``
            inside (the soft limits).
    """

    def __init__(self, limits: JointLimits, dt: float, gain: float | ArrayLike = 10.0,
                 margin: float | ArrayLike = 0.0) -> None:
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
        self.rated = limits
        self.limits = _soft_limits(limits, margin)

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

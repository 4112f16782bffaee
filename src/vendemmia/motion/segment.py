"""One end-effector trajectory segment to a goal pose with trapezoidal velocity profiles.

The paper's Trajectory Generation module (Section III-B) connects waypoints that are all
stops, so a segment ends at rest. The translation and the rotation vector r of the turn
(R(t) = exp([r]×) R0, :mod:`~vendemmia.motion.rotation_chart`) are split into straight 1-D
axes (:mod:`~vendemmia.motion.decomposition`; from rest one each, along p1 − p0 and along
log(R1 R0ᵀ)), and Ruckig with ``max_jerk = inf`` plans a time-optimal trapezoid per axis, all
ending together; axes whose starts are proportional to their distances (always from rest)
share one profile scaled onto each whenever that is as fast (phase synchronisation,
:mod:`~vendemmia.motion.profiles`). From rest the pose thus runs on the straight line and on
the geodesic R0 exp(s log(R0ᵀ R1)), and the duration is the larger of the translational and
rotational trapezoids; the faster part is a scaled copy of the slower one (both at the same
fraction s of the way) whenever that copy keeps to its own limits — always when
v_max/ω_max = a_max/α_max, as with the defaults — and otherwise keeps its own trapezoid of the
same duration, because one profile under both pairs of limits would then be slower than
either. Ruckig's own phase synchronisation is not used as is: it tests proportionality
exactly and falls back to independent profiles on rounding noise (re-planning to the same
goal would bend the time law). From a moving start (a target changed while the arm moves)
each part gets a second axis across the first, the limits split between the two so that the
norms stay within them; the plan is continuous in pose and twist, bends toward the goal and
is time-optimal for that split. Accelerations jump at the switching times (infinite jerk), so
a start acceleration is the sample before t = 0 but does not shape the plan. A sample is one
evaluation of Ruckig's piecewise polynomials and plain-float arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import InputError
from vendemmia.geometry import quat_to_matrix, rotation_log
from vendemmia.motion.decomposition import decompose
from vendemmia.motion.limits import MotionLimits
from vendemmia.motion.profiles import Axis, Profiles, plan_profiles
from vendemmia.motion.rotation_chart import (
    CURVATURE_BOUND,
    Quaternion,
    Vector3,
    angular_velocity_acceleration,
    rotate_quaternion,
)
from vendemmia.types import EndEffectorTarget
from vendemmia.validation import FloatArray, as_vector

#: A quaternion's norm may differ from 1 by this much (rounding); beyond, it is an error.
UNIT_TOLERANCE = 1e-6
_ZERO3 = (0.0, 0.0, 0.0)


def _unit_quaternion(field: str, value: ArrayLike) -> FloatArray:
    quaternion = as_vector(field, value, 4)
    norm = float(np.linalg.norm(quaternion))
    if norm < 1e-9:
        raise InputError(field, "quaternion has zero norm")
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        raise InputError(field, f"not a unit quaternion (norm {norm:.6g})")
    return quaternion / norm


def _time(t: float) -> float:
    try:
        value = float(t)
    except (TypeError, ValueError) as exc:
        raise InputError("t", f"expected a number, got {type(t).__name__}") from exc
    if not math.isfinite(value):
        raise InputError("t", f"must be finite, got {t!r}")
    return value


def _combine(directions: Sequence[Vector3], values: Sequence[float], first: int) -> Vector3:
    """Σ_k directions[k] · values[first + k]."""
    x = y = z = 0.0
    for k, direction in enumerate(directions):
        value = values[first + k]
        x += direction[0] * value
        y += direction[1] * value
        z += direction[2] * value
    return (x, y, z)


class Segment:
    """A trajectory of one end-effector from a start state to a goal pose at rest.

    Args:
        start_position: p0 (m), world frame (3,).
        start_orientation: unit quaternion (w, x, y, z) of R0.
        goal_position: p1 (m) (3,).
        goal_orientation: unit quaternion (w, x, y, z) of R1.
        limits: speed and acceleration limits (defaults: :class:`MotionLimits`).
        start_linear_velocity: ṗ(0) (m/s); over ``limits.linear_speed`` (limits lowered while
            the arm moves), the speed is first brought down to it at the acceleration limit.
        start_angular_velocity: ω(0) (rad/s), world frame; the same.
        start_linear_acceleration: p̈ before t = 0 (m/s²).
        start_angular_acceleration: α before t = 0 (rad/s²).

    Time t (s) counts from the start of the segment. Raises
    :class:`vendemmia.errors.InputError` naming the field on a bad argument (wrong shape, NaN,
    a quaternion of zero or non-unit norm).
    """

    def __init__(
        self,
        start_position: ArrayLike,
        start_orientation: ArrayLike,
        goal_position: ArrayLike,
        goal_orientation: ArrayLike,
        limits: MotionLimits | None = None,
        *,
        start_linear_velocity: ArrayLike = _ZERO3,
        start_angular_velocity: ArrayLike = _ZERO3,
        start_linear_acceleration: ArrayLike = _ZERO3,
        start_angular_acceleration: ArrayLike = _ZERO3,
    ) -> None:
        limits = MotionLimits() if limits is None else limits
        if not isinstance(limits, MotionLimits):
            raise InputError("limits", f"expected MotionLimits, got {type(limits).__name__}")
        p0 = as_vector("start_position", start_position, 3).copy()
        q0 = _unit_quaternion("start_orientation", start_orientation)
        p1 = as_vector("goal_position", goal_position, 3).copy()
        q1 = _unit_quaternion("goal_orientation", goal_orientation)
        v0 = as_vector("start_linear_velocity", start_linear_velocity, 3).copy()
        w0 = as_vector("start_angular_velocity", start_angular_velocity, 3).copy()
        a0 = as_vector("start_linear_acceleration", start_linear_acceleration, 3).copy()
        alpha0 = as_vector(
            "start_angular_acceleration", start_angular_acceleration, 3
        ).copy()
        self._limits = limits
        self._start = EndEffectorTarget(p0, q0, v0, w0, a0, alpha0)
        self._goal = EndEffectorTarget.hold(p1, q1)
        rotation = rotation_log(quat_to_matrix(q1) @ quat_to_matrix(q0).T)
        self._linear = decompose(p1 - p0, v0, limits.linear_speed, limits.linear_acceleration)
        self._angular = decompose(
            rotation, w0, limits.angular_speed, limits.angular_acceleration,
            curvature=CURVATURE_BOUND,
        )
        self._p0: Vector3 = (float(p0[0]), float(p0[1]), float(p0[2]))
        self._q0: Quaternion = (float(q0[0]), float(q0[1]), float(q0[2]), float(q0[3]))
        self._linear_directions = tuple(axis.direction for axis in self._linear)
        self._angular_directions = tuple(axis.direction for axis in self._angular)
        axes: tuple[Axis, ...] = self._linear + self._angular
        self._profiles: Profiles | None = None
        self._duration = 0.0
        if axes:
            self._profiles = plan_profiles(axes)
            self._duration = self._profiles.duration

    @classmethod
    def from_sample(
        cls,
        start: EndEffectorTarget,
        goal_position: ArrayLike,
        goal_orientation: ArrayLike,
        limits: MotionLimits | None = None,
    ) -> Segment:
        """A segment from a sampled (possibly moving) state, e.g. another segment's sample."""
        if not isinstance(start, EndEffectorTarget):
            raise InputError("start", f"expected EndEffectorTarget, got {type(start).__name__}")
        return cls(
            start.position, start.orientation, goal_position, goal_orientation, limits,
            start_linear_velocity=start.linear_velocity,
            start_angular_velocity=start.angular_velocity,
            start_linear_acceleration=start.linear_acceleration,
            start_angular_acceleration=start.angular_acceleration,
        )

    @property
    def duration(self) -> float:
        """T (s): the sample is the goal at rest from T on (0 for a zero-length segment)."""
        return self._duration

    @property
    def limits(self) -> MotionLimits:
        """The limits the segment was planned with."""
        return self._limits

    @property
    def start(self) -> EndEffectorTarget:
        """The start state as given (the sample for t < 0)."""
        return self._start

    @property
    def goal(self) -> EndEffectorTarget:
        """The goal pose at rest (the sample for t ≥ T)."""
        return self._goal

    def arrived(self, t: float) -> bool:
        """Whether the segment is at its goal, at rest, at time ``t`` (s)."""
        return _time(t) >= self._duration

    def sample(self, t: float) -> EndEffectorTarget:
        """x_d, v_d = [ṗ_d; ω_d] and a_d = [p̈_d; α_d] at time ``t`` (s), world frame.

        Before 0 the start state; from :attr:`duration` on the goal at rest (the same objects
        every time). In between, the quaternion's sign follows the start's.
        """
        t = _time(t)
        if t < 0.0:
            return self._start
        if t >= self._duration or self._profiles is None:
            return self._goal
        values, rates, accelerations = self._profiles.at_time(t)
        linear, angular = self._linear_directions, self._angular_directions
        offset = _combine(linear, values, 0)
        p0 = self._p0
        position = (p0[0] + offset[0], p0[1] + offset[1], p0[2] + offset[2])
        split = len(linear)  # the rotation's axes follow the translation's
        r = _combine(angular, values, split)
        r_rate = _combine(angular, rates, split)
        r_acceleration = _combine(angular, accelerations, split)
        if len(angular) > 1:
            omega, alpha = angular_velocity_acceleration(r, r_rate, r_acceleration)
        else:  # r, ṙ and r̈ along one axis: ω = ṙ and α = r̈ exactly
            omega, alpha = r_rate, r_acceleration
        return EndEffectorTarget.from_numbers((  # (checked once, in the constructor)
            *position, *rotate_quaternion(r, self._q0), *_combine(linear, rates, 0), *omega,
            *_combine(linear, accelerations, 0), *alpha,
        ))

    def replan(
        self,
        t: float,
        goal_position: ArrayLike,
        goal_orientation: ArrayLike,
        limits: MotionLimits | None = None,
    ) -> Segment:
        """A new segment toward a new goal from this one's sample at ``t`` (s).

        The new segment's time 0 is this one's ``t``: pose and twist are continuous across.
        ``limits`` default to this segment's.
        """
        limits = self._limits if limits is None else limits
        return Segment.from_sample(self.sample(t), goal_position, goal_orientation, limits)

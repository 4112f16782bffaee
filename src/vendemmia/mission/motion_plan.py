"""The working arm's current trajectory segment, in the loop's simulated time.

A new goal given while a segment is under way starts from where the desired trajectory is
then (its sample, moving), so the desired pose and velocity never jump; once a segment has
ended (or with none yet, or after hand-guiding, when the controller re-anchors at the tool's
pose) the next starts from the TCP's actual pose at rest, which a load or a contact may hold
off the last goal; so does a segment the arm is not following (more than ``FOLLOWING`` off).
"""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np

from vendemmia.errors import InputError
from vendemmia.geometry import matrix_to_quat
from vendemmia.mission.config import MotionSettings
from vendemmia.motion import MotionLimits, Segment
from vendemmia.robot.kinematics import Pose
from vendemmia.types import EndEffectorTarget
from vendemmia.validation import FloatArray

FOLLOWING = 0.01  # m: an arm this close to its desired pose is following its segment


class ArmMotion:
    """The working arm's segment: plan, sample, arrival (see the module docstring)."""

    def __init__(self, settings: MotionSettings) -> None:
        self.limits = MotionLimits(
            linear_speed=settings.linear_speed,
            linear_acceleration=settings.linear_acceleration,
            angular_speed=settings.angular_speed,
            angular_acceleration=settings.angular_acceleration,
        )
        self.transport_limits = replace(
            self.limits, linear_speed=settings.transport_speed,
            angular_speed=settings.transport_angular_speed)
        self._segment: Segment | None = None
        self._start_time = 0.0
        self.arm: str | None = None  # whose segment it is
        self._sampled: tuple[float, EndEffectorTarget] | None = None  # (time, sample)

    @property
    def active(self) -> bool:
        """Whether a segment is being followed."""
        return self._segment is not None

    @property
    def end_time(self) -> float:
        """Simulated time (s) at which the segment arrives."""
        return self._start_time + (0.0 if self._segment is None else self._segment.duration)

    def clear(self) -> None:
        """Drop the segment (the controller then holds its anchor)."""
        self._segment = None

    def plan_from(self, arm: str, actual: Pose, goal: Pose, time: float,
                  speed_scale: float = 1.0, transport: bool = False) -> None:
        """A segment of ``arm`` to ``goal`` starting at ``time`` (s): from the current sample
        while a segment of the same arm is under way, else from ``actual`` at rest; its
        speeds and accelerations ``speed_scale`` (0 < scale ≤ 1) times the settings' (the
        transport speeds with ``transport``, away from the plant)."""
        if not 0.0 < speed_scale <= 1.0:
            raise InputError("speed_scale", f"must be in (0, 1], got {speed_scale!r}")
        base = self.transport_limits if transport else self.limits
        limits = base if speed_scale == 1.0 else MotionLimits(
            *(speed_scale * getattr(base, f.name) for f in fields(MotionLimits)))
        goal_q = matrix_to_quat(goal.rotation)
        now = None
        if self._segment is not None and arm == self.arm and not self.arrived(time):
            now = self.sample(time)
            if float(np.linalg.norm(now.position - actual.position)) > FOLLOWING:
                now = None  # the arm is not following it (held off): start where it is
        if now is not None:
            self._segment = Segment(
                now.position, now.orientation, goal.position, goal_q, limits,
                start_linear_velocity=now.linear_velocity,
                start_angular_velocity=now.angular_velocity,
                start_linear_acceleration=now.linear_acceleration,
                start_angular_acceleration=now.angular_acceleration,
            )
        else:
            self._segment = Segment(actual.position, matrix_to_quat(actual.rotation),
                                    goal.position, goal_q, limits)
        self._start_time = time
        self._sampled = None
        self.arm = arm

    def sample(self, time: float) -> EndEffectorTarget:
        """The desired pose, twist and acceleration at ``time`` (s)."""
        if self._segment is None:
            raise RuntimeError("no segment")
        if self._sampled is None or self._sampled[0] != time:  # (one sample per tick)
            self._sampled = (time, self._segment.sample(time - self._start_time))
        return self._sampled[1]

    def position(self, time: float) -> FloatArray:
        """The desired position at ``time`` (m)."""
        return self.sample(time).position

    def arrived(self, time: float) -> bool:
        """Whether the segment's time law has ended at ``time``."""
        return self._segment is not None and time >= self.end_time

"""What one control tick returns."""

from __future__ import annotations

from enum import Enum
from typing import NamedTuple

from vendemmia.hqp import HqpResult
from vendemmia.robot.kinematics import Pose
from vendemmia.types import ArmMode
from vendemmia.validation import FloatArray


class ControlStatus(Enum):
    """Outcome of a control tick."""

    OK = "ok"
    """Every level of the hierarchy was solved."""
    DEGRADED = "degraded"
    """A level failed in the solver; its tasks were dropped, higher levels still hold."""
    INPUT_REJECTED = "input_rejected"
    """A reading was malformed (NaN, Inf, wrong shape): the command is zero velocity."""


class ControlOutput(NamedTuple):
    """The joint-velocity command of one tick and why it is what it is.

    Attributes:
        qdot: joint velocity command (rad/s or m/s), controlled-joint order; always finite.
        status: see :class:`ControlStatus`.
        reason: empty when OK; otherwise what went wrong (names the bad field or level).
        modes: the mode of every arm during this tick.
        tcp_pose_array: per arm the TCP pose at this tick's q, (arms, 12): position (m) and
            rotation (row-major, frame → world), world frame; no rows when the input was
            rejected. :attr:`tcp_poses` gives them as :class:`Pose` s.
        tcp_twists: predicted TCP twists J q̇ (arms×6, [m/s; rad/s], world frame).
        box_relaxation: largest amount (rad/s or m/s) by which a CBF bound had to be moved to
            fit the velocity limits (non-zero only while a joint is outside its range).
        hqp: the solver's per-level report (None when the input was rejected).
    """

    qdot: FloatArray
    status: ControlStatus
    reason: str
    modes: dict[str, ArmMode]
    tcp_pose_array: FloatArray
    tcp_twists: FloatArray
    box_relaxation: float
    hqp: HqpResult | None

    @property
    def ok(self) -> bool:
        """True when the tick solved every level."""
        return self.status is ControlStatus.OK

    @property
    def tcp_poses(self) -> tuple[Pose, ...]:
        """The TCP poses at this tick's q (empty when the input was rejected)."""
        return tuple(Pose(p[:3], p[3:12].reshape(3, 3)) for p in self.tcp_pose_array)

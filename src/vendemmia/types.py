"""Plain data types exchanged between layers (planning → control, control → logging)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike

from vendemmia.geometry import quat_to_matrix, quat_to_matrix_entries
from vendemmia.validation import FloatArray, as_bounded_vector, as_quaternion


class ArmMode(Enum):
    """Control mode of one arm (paper Section III-C)."""

    AUTONOMOUS = "autonomous"
    """The arm tracks its planned trajectory through the admittance task (Eq. 24)."""
    HAND_GUIDING = "hand_guiding"
    """The operator leads: a free mass–damper, K_P = 0, v_d = a_d = 0 (Eq. 25–26)."""


#: Where each field starts in :attr:`EndEffectorTarget.packed` (compiled code reads it by
#: these names): p_d (3), R_d row-major (9), v_d (6), a_d (6).
PACKED_POSITION, PACKED_ROTATION, PACKED_TWIST, PACKED_ACCELERATION = 0, 3, 12, 18
#: Length of :attr:`EndEffectorTarget.packed`.
TARGET_SIZE = 24
_POSITION = slice(PACKED_POSITION, PACKED_POSITION + 3)
_ROTATION = slice(PACKED_ROTATION, PACKED_ROTATION + 9)
_TWIST = slice(PACKED_TWIST, PACKED_TWIST + 6)
_ACCELERATION = slice(PACKED_ACCELERATION, PACKED_ACCELERATION + 6)


def _zero3() -> FloatArray:
    return np.zeros(3)


@dataclass(frozen=True)
class EndEffectorTarget:
    """One sample of a desired end-effector trajectory (paper Eq. 13), world frame.

    Every field is checked when the sample is built: real numbers of the right shape, finite
    and within ±1e9 (:data:`~vendemmia.validation.PHYSICAL_LIMIT`), the quaternion not zero;
    an :class:`~vendemmia.InputError` names the field (``target.position``, …) otherwise.

    Attributes:
        position: desired TCP position p_d (m).
        orientation: desired orientation o_d as a unit quaternion (w, x, y, z).
        linear_velocity: ṗ_d (m/s).
        angular_velocity: ω_d (rad/s).
        linear_acceleration: p̈_d (m/s²).
        angular_acceleration: α_d (rad/s²).
    """

    position: FloatArray
    orientation: FloatArray
    linear_velocity: FloatArray = field(default_factory=_zero3)
    angular_velocity: FloatArray = field(default_factory=_zero3)
    linear_acceleration: FloatArray = field(default_factory=_zero3)
    angular_acceleration: FloatArray = field(default_factory=_zero3)

    def __post_init__(self) -> None:
        for name in (
            "position",
            "linear_velocity",
            "angular_velocity",
            "linear_acceleration",
            "angular_acceleration",
        ):
            vector = as_bounded_vector(f"target.{name}", getattr(self, name), 3)
            object.__setattr__(self, name, vector)
        object.__setattr__(
            self, "orientation", as_quaternion("target.orientation", self.orientation)
        )
        packed = np.empty(TARGET_SIZE)
        packed[_POSITION] = self.position
        packed[_ROTATION] = quat_to_matrix(self.orientation).ravel()
        packed[_TWIST] = (*self.linear_velocity, *self.angular_velocity)
        packed[_ACCELERATION] = (*self.linear_acceleration, *self.angular_acceleration)
        packed.flags.writeable = False
        object.__setattr__(self, "_packed", packed)

    @property
    def packed(self) -> FloatArray:
        """The sample as one read-only vector, the layout the compiled control tick reads:
        ``[p_d (3), R_d row-major (9), v_d (6), a_d (6)]`` (see :data:`TARGET_SIZE`)."""
        return self._packed  # type: ignore[attr-defined, no-any-return]

    @property
    def rotation(self) -> FloatArray:
        """The desired orientation as a rotation matrix (frame → world)."""
        return self.packed[_ROTATION].reshape(3, 3)

    @property
    def twist(self) -> FloatArray:
        """v_d = [ṗ_d; ω_d] (6,)."""
        return self.packed[_TWIST]

    @property
    def acceleration(self) -> FloatArray:
        """a_d = [p̈_d; α_d] (6,)."""
        return self.packed[_ACCELERATION]

    @classmethod
    def from_numbers(cls, numbers: FloatArray | tuple[float, ...]) -> EndEffectorTarget:
        """A target from one float64 vector of 19 numbers ``[p_d (3), o_d (4, unit), ṗ_d (3),
        ω_d (3), p̈_d (3), α_d (3)]`` that its maker has already checked (finite, a unit
        quaternion): the trajectory generator, which validates its inputs once per segment
        and samples 500 times a second. It skips the per-field checks, which cost more than a
        control tick; user input goes through the constructor."""
        v = np.array(numbers, dtype=np.float64)
        quaternion = v[3:7]
        quaternion /= math.sqrt(quaternion.dot(quaternion))  # (rounding in the maker's arithmetic)
        v.flags.writeable = False
        values = v.tolist()
        packed = np.array((*values[0:3], *quat_to_matrix_entries(*values[3:7]), *values[7:19]))
        packed.flags.writeable = False
        target = object.__new__(cls)
        target.__dict__.update(  # (frozen: the fields are set once, here)
            position=v[0:3], orientation=quaternion, linear_velocity=v[7:10],
            angular_velocity=v[10:13], linear_acceleration=v[13:16],
            angular_acceleration=v[16:19], _packed=packed)
        return target

    @classmethod
    def hold(cls, position: ArrayLike, orientation: ArrayLike) -> EndEffectorTarget:
        """A motionless target at a pose (checked as the constructor checks it)."""
        return cls(position, orientation)  # type: ignore[arg-type]

"""What goes into the world each tick (RobotCommand) and what comes out (WorldState).

Joint vectors follow ``vendemmia.robot.farming_robot.JOINT_NAMES`` (21 joints: base x, y, yaw,
torso yaw, lift, left arm 1–7, right arm 1–7, head pan, tilt). Arms are ``"left"`` and
``"right"``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import InputError
from vendemmia.robot.farming_robot import ARMS, JOINT_NAMES
from vendemmia.validation import FloatArray, as_vector

N_JOINTS = len(JOINT_NAMES)
_SHAPE = (N_JOINTS,)
_T = TypeVar("_T")
_dot = np.dot
_F64 = np.dtype(np.float64)

# Event kinds.
GRASP_OK = "grasp_ok"
GRASP_FAILED = "grasp_failed"
CUT_OK = "cut_ok"
CUT_FAILED = "cut_failed"
RELEASED = "released"
HARVESTED = "harvested"
DROPPED = "dropped"
OPERATOR = "operator"


def _arm_flags(field_name: str, value: Mapping[str, bool] | None) -> dict[str, bool]:
    flags = dict.fromkeys(ARMS, False)
    if value is None or (type(value) is dict and not value):  # every arm open (cheap)
        return flags
    if not isinstance(value, Mapping):
        raise InputError(field_name, f"expected a mapping arm -> bool, got {type(value).__name__}")
    for arm, closed in value.items():
        if arm not in flags:
            raise InputError(field_name, f"unknown arm {arm!r} (expected one of {ARMS})")
        if not isinstance(closed, (bool, np.bool_)):
            raise InputError(field_name, f"{arm}: expected a bool, got {type(closed).__name__}")
        flags[arm] = bool(closed)
    return flags


_new = object.__new__
_set = object.__setattr__


def new_frozen(cls: type[_T], **fields: object) -> _T:
    """An instance of the frozen dataclass ``cls`` from already checked ``fields`` (all of
    them), without the dataclass ``__init__`` (≈ 4× cheaper; for the world's hot path)."""
    obj = _new(cls)
    _set(obj, "__dict__", fields)
    return obj


@dataclass(frozen=True)
class RobotCommand:
    """One tick's command.

    Attributes:
        joint_velocities: (21,) rad/s or m/s in ``JOINT_NAMES`` order; the velocity actuators
            clip them to the joint's velocity limit.
        gripper_closed: arm → close the gripper (missing arms: open).
        scissors_closed: arm → close the scissors (missing arms: open).
    """

    joint_velocities: FloatArray = field(default_factory=lambda: np.zeros(N_JOINTS))
    gripper_closed: Mapping[str, bool] = field(default_factory=dict)
    scissors_closed: Mapping[str, bool] = field(default_factory=dict)

    def __post_init__(self) -> None:
        v = self.joint_velocities
        # Fast path for what a controller hands over every tick: a finite float64 (21,) array
        # (the dot is finite only if every entry is; a huge one overflows it: full check).
        if not (type(v) is np.ndarray and v.dtype is _F64 and v.shape == _SHAPE
                and math.isfinite(_dot(v, v))):
            v = as_vector("joint_velocities", v, N_JOINTS)
        object.__setattr__(self, "joint_velocities", v)
        object.__setattr__(self, "gripper_closed", _arm_flags("gripper_closed",
                                                               self.gripper_closed))
        object.__setattr__(self, "scissors_closed", _arm_flags("scissors_closed",
                                                                self.scissors_closed))

    @classmethod
    def zero(cls) -> RobotCommand:
        """All joints still, grippers and scissors open."""
        return cls()

    @classmethod
    def from_velocities(cls, joint_velocities: ArrayLike, **kwargs: Mapping[str, bool]
                        ) -> RobotCommand:
        """A command from a velocity vector (and optional gripper/scissors flags)."""
        return cls(np.asarray(joint_velocities, dtype=float), **kwargs)


@dataclass(frozen=True)
class WristReading:
    """A wrist force/torque sensor's reading (see ``wrist_sensor`` for the sign convention).

    Attributes:
        force: (3,) N in the sensor frame.
        torque: (3,) N·m in the sensor frame, about the sensor origin.
        sensor_to_world: 4×4 pose of the sensor frame (the ``{arm}_ft`` site) in the world.
    """

    force: FloatArray
    torque: FloatArray
    sensor_to_world: FloatArray

    @property
    def wrench(self) -> FloatArray:
        """(6,) [force; torque] in the sensor frame."""
        return np.concatenate([self.force, self.torque])


@dataclass(frozen=True)
class Event:
    """Something the world did: (time, kind, detail), e.g. (3.2, "cut_ok", "right bunch1")."""

    time: float
    kind: str
    detail: str
    arm: str | None = None
    bunch: int | None = None


@dataclass(frozen=True)
class WorldState:
    """The world's state after a step.

    Attributes:
        time: simulation time (s).
        q, qdot: (21,) joint positions and velocities in ``JOINT_NAMES`` order.
        wrist: arm → its force/torque reading.
        gripper: arm → gripper opening state in [0, 1] (0 open, 1 closed).
        scissors: arm → scissors state in [0, 1] (0 open, 1 closed).
        held: arm → index of the bunch it holds, or None.
        harvested: indices of the bunches counted in the container.
        events: every event so far, in order.
    """

    time: float
    q: FloatArray
    qdot: FloatArray
    wrist: Mapping[str, WristReading]
    gripper: Mapping[str, float]
    scissors: Mapping[str, float]
    held: Mapping[str, int | None]
    harvested: tuple[int, ...]
    events: tuple[Event, ...]

    def events_of(self, kind: str) -> list[Event]:
        """The events of one kind."""
        return [e for e in self.events if e.kind == kind]

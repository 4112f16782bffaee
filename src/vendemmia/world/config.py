"""The world's settings: ``WorldConfig`` and the checks of its fields.

The tools' tolerances default to the tool's geometry (``robot/farming_robot.py``); the force
that tears a peduncle, the speed and time under which a free bunch counts as at rest, the
look of the scene and the sensors' noise are set here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vendemmia.errors import InputError
from vendemmia.robot.farming_robot import TOOL_ANGLE, TOOL_ANGLE_MAX, TOOL_MARGIN, TOOL_MARGIN_MAX
from vendemmia.world.depth_noise import DepthNoiseModel
from vendemmia.world.operator import OperatorConfig
from vendemmia.world.wrist_sensor import WristSensorConfig

# The force that tears a grape peduncle from its cane (N). No measured tensile strength of
# table-grape peduncles was at hand: 80 N is an assumption, ≈ 1.5–2.5 MPa over the
# peduncles' 32–55 mm² cross-section (radius 3.2–4.2 mm), an order of magnitude above the
# weight of the heaviest bunch (≈ 6 N) and well below what the arm can pull (it pulled 395 N
# on an uncut stem); set ``WorldConfig.break_force`` from a measurement of the variety.
BREAK_FORCE = 80.0


def _check_range(name: str, value: object, low: float, high: float,
                 low_open: bool = False) -> float:
    """``value`` as a float in [low, high] (or (low, high]), else InputError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(name, f"expected a number, got {type(value).__name__}")
    number = float(value)
    bad_low = number <= low if low_open else number < low
    if not math.isfinite(number) or bad_low or number > high:
        bracket = "(" if low_open else "["
        raise InputError(name, f"must be in {bracket}{low:g}, {high:g}], got {value!r}")
    return number


@dataclass(frozen=True)
class WorldConfig:
    """Settings of the world.

    Attributes:
        wrist_sensor: bias and noise of the F/T sensors (noise on by default).
        depth_noise: the depth camera's noise model.
        operator: the simulated operator's parameters.
        grasp_tolerance: m, the margin around the jaws' closing volume a stem may lie in
            for a grasp to hold, in [0, TOOL_MARGIN_MAX] (5 mm).
        cut_tolerance: m, the margin around the blades' cutting region, in [0, 5 mm].
        grasp_angle_tolerance, cut_angle_tolerance: rad, the largest angle between the stem
            and the TCP's z axis (the jaws' and blades' normal), in (0, TOOL_ANGLE_MAX].
        break_force: N, the pull on a peduncle that tears it (``BREAK_FORCE``), in (0, 1000].
        settle_speed: m/s below which a free bunch counts as at rest, in (0, 1];
            ``settle_time`` s it must stay so, in (0, 2].
        vineyard_look, shadows: draw the look of ``world/look.py`` (else the schematic one,
            perception's constants were fitted on it; the physics is the same), and with it
            the sun's shadows (costly, ``docs/world.md``). See :meth:`vineyard`.

    Raises:
        InputError: naming the field that is of the wrong type, not finite or out of range.
    """

    wrist_sensor: WristSensorConfig = field(default_factory=WristSensorConfig)
    depth_noise: DepthNoiseModel = field(default_factory=DepthNoiseModel)
    operator: OperatorConfig = field(default_factory=OperatorConfig)
    grasp_tolerance: float = TOOL_MARGIN
    cut_tolerance: float = TOOL_MARGIN
    grasp_angle_tolerance: float = TOOL_ANGLE
    cut_angle_tolerance: float = TOOL_ANGLE
    break_force: float = BREAK_FORCE
    settle_speed: float = 0.05
    settle_time: float = 0.3
    vineyard_look: bool = False
    shadows: bool = False

    @classmethod
    def vineyard(cls, **changes: object) -> WorldConfig:
        """The vineyard's look and :meth:`DepthNoiseModel.stereo` depth (with ``changes``)."""
        return cls(**{"vineyard_look": True, "depth_noise": DepthNoiseModel.stereo(), **changes})

    def __post_init__(self) -> None:
        for name, kind in (("wrist_sensor", WristSensorConfig), ("depth_noise", DepthNoiseModel),
                           ("operator", OperatorConfig), ("vineyard_look", bool),
                           ("shadows", bool)):
            if not isinstance(getattr(self, name), kind):
                raise InputError(name, f"expected a {kind.__name__}, got "
                                 f"{type(getattr(self, name)).__name__}")
        ranges = {
            "grasp_tolerance": (0.0, TOOL_MARGIN_MAX, False),
            "cut_tolerance": (0.0, TOOL_MARGIN_MAX, False),
            "grasp_angle_tolerance": (0.0, TOOL_ANGLE_MAX, True),
            "cut_angle_tolerance": (0.0, TOOL_ANGLE_MAX, True),
            "break_force": (0.0, 1000.0, True),
            "settle_speed": (0.0, 1.0, True),
            "settle_time": (0.0, 2.0, True),
        }
        for name, (low, high, low_open) in ranges.items():
            object.__setattr__(self, name, _check_range(name, getattr(self, name), low, high,
                                                        low_open))

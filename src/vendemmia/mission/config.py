"""The harvest's settings: one validated configuration, from a TOML file or the defaults.

The defaults are the paper's where it gives a figure (Section IV: release thresholds
f_min = 3 N, τ_min = 1 N·m held for 3 s; perception's confidence threshold 0.9; the admittance
gains of Eq. 27 live in the controller's own configuration) and otherwise what a harvesting
arm working beside people would use. Every field is checked (type, finiteness, range) by
pydantic; a bad value raises :class:`~vendemmia.errors.InputError` naming the field, e.g.
``release.force_threshold``.

A TOML file holds the same sections as the classes below, any field left out keeps its
default::

    [release]
    force_threshold = 3.0     # N
    torque_threshold = 1.0    # N·m
    hold_time = 3.0           # s

    [motion]
    linear_speed = 0.15       # m/s

    [world]
    look = "vineyard"         # or "default"
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from vendemmia.errors import InputError

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Probability = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class ReleaseSettings(_Section):
    """When the operator has let go (Section IV): ‖f‖ ≤ ``force_threshold`` (N) and ‖τ‖ ≤
    ``torque_threshold`` (N·m) on the processed wrench for more than ``hold_time`` (s),
    once the operator has held the tool: a force above ``grab_force`` (N) for ``grab_time``
    (s). An operator who brings the tool only a few centimetres pushes with 2–3 N (the
    free arm moves at f / K_D, ≈ 4 mm/s per newton); at rest, and drifting with no operator
    for a minute, the processed force stays below 0.6 N."""

    force_threshold: Positive = 3.0
    torque_threshold: Positive = 1.0
    hold_time: Positive = 3.0
    grab_force: Positive = 1.5
    grab_time: NonNegative = 0.2


class MotionSettings(_Section):
    """Trapezoidal profiles of the end-effector (m/s, m/s², rad/s, rad/s²).

    ``linear_speed`` and ``angular_speed`` hold near the plant (to the viewpoint, the
    approach, the grasp, drawing the bunch out); ``transport_speed`` (m/s) and
    ``transport_angular_speed`` (rad/s) away from it, carrying the bunch to the container
    and going back to observe: 0.25 m/s is ISO 10218-1's reduced speed for a robot beside
    people. The accelerations are the same for both."""

    linear_speed: Positive = 0.15
    linear_acceleration: Positive = 0.3
    angular_speed: Positive = 0.6
    angular_acceleration: Positive = 1.2
    transport_speed: Positive = 0.25
    transport_angular_speed: Positive = 1.0


class HarvestSettings(_Section):
    """The harvest's waypoints and checks.

    Attributes:
        pre_grasp_distance: m back from the cut pose along the approach direction.
        cane_clearance: m further down the stem than the perceived cut point the blades
            close, to keep the fingers off the shoot that runs on past the peduncle's
            junction; at most as far as keeps the fingers ``berry_clearance`` (m) above the
            bunch's top (as perceived). Where the operator left the tool, it grasps as left.
        draw_back_distance: m the held bunch is drawn straight back along the approach after
            the cut, out of the canopy (canes reach 10–20 cm toward the robot).
        lift_height: m the held bunch is then raised.
        place_clearance: m between the container's rim and the held bunch's bottom when it
            is carried over the container.
        bunch_length: m a held bunch is taken to hang below the fingers at least, where
            perception saw less of it (an occluded bunch shows a part); table-grape bunches
            are 10–30 cm long, the world's 13–29 cm from the peduncle's junction.
        settle_time: s the robot holds still before a camera frame is taken.
        gripper_close_time: s allowed for the fingers to close; ``scissors_close_time`` for the
            blades.
        hold_check_lift: m the closed fingers are raised before the cut: holding the stem,
            they take the bunch's weight off it, a load of ``hold_check_load`` (N) or more (a
            0.15 kg bunch, the lightest expected, weighs 1.5 N); closed on nothing, or on a
            berry beside the stem, the wrist feels a fraction of it.
        payload_threshold: N of vertical load on the wrist (processed: the gripper's weight
            removed) after the cut that tells the fingers hold the bunch (a 0.15 kg bunch
            weighs 1.5 N); the lift then checks the stem no longer holds it.
        arrive_tolerance: m from the goal within which a segment has arrived.
        tracking_error: m between the TCP and its target beyond which a goal is not reached.
        goal_timeout: s beyond a segment's planned duration before a goal counts as failed.
        patience: s of waiting for the operator (to come and to let go) before giving up on a
            bunch.
        cut_retries: looks again after a failed cut before asking for help.
        min_score: perception's confidence threshold (paper: 0.9).
        detector: perception's bunch detector: ``classical`` (the colour detector, fitted on
            the default frames) or ``learned`` (the shipped network, one ONNX Runtime
            thread; docs/perception.md).
        wrist_view_distance: m from the predicted peduncle to the wrist camera.
        max_bunches: stop after this many bunches attempted.
        max_help_requests: requests for help with one bunch before giving it up.
        max_sim_time: s of simulated time after which the run stops.
    """

    pre_grasp_distance: Positive = 0.10
    cane_clearance: NonNegative = 0.018
    berry_clearance: NonNegative = 0.01
    draw_back_distance: Positive = 0.2
    lift_height: Positive = 0.03
    place_clearance: Positive = 0.05
    bunch_length: Positive = 0.2
    settle_time: NonNegative = 0.3
    gripper_close_time: Positive = 0.6
    scissors_close_time: Positive = 0.6
    payload_threshold: Positive = 0.8
    hold_check_lift: Positive = 0.015
    hold_check_load: Positive = 1.5
    arrive_tolerance: Positive = 0.01
    tracking_error: Positive = 0.05
    goal_timeout: Positive = 5.0
    patience: Positive = 60.0
    cut_retries: Annotated[int, Field(ge=0, le=5)] = 1
    min_score: Annotated[float, Field(ge=0.0, le=1.0)] = 0.9
    detector: Literal["classical", "learned"] = "classical"
    wrist_view_distance: Positive = 0.3
    max_bunches: Annotated[int, Field(ge=1, le=100)] = 10
    max_help_requests: Annotated[int, Field(ge=1, le=20)] = 3
    max_sim_time: Positive = 240.0


class RecordSettings(_Section):
    """What the run folder gets: the bag's rate (Hz of the 500 Hz loop), the video's."""

    bag_rate: Positive = 100.0
    video_rate: Positive = 10.0


class FaultSettings(_Section):
    """Faults injected on purpose (tests, campaigns); none by default.

    The wrench and camera faults are applied by :mod:`vendemmia.mission.faults` between
    what the world senses and what the mission sees; the operator faults configure the
    simulated operator. Times are simulated seconds from the start of the run.

    Attributes:
        cut_miss: m by which the first ``cut_miss_count`` perceived cut poses are shifted back
            along the approach, so that the jaws stop short of the stem and the cut fails.
        wrench_noise: N, RMS of white noise added to the force readings during a burst;
            ``wrench_noise_torque`` N·m, to the torque readings.
        wrench_noise_start: s, when the first burst starts; ``wrench_noise_duration`` s, how
            long each lasts (0: no burst); ``wrench_noise_period`` s between burst starts
            (0: a single burst).
        wrench_nan_at: s, when the readings become NaN (None: never), for
            ``wrench_nan_ticks`` ticks of 2 ms.
        wrench_bias: (3,) N added to the force readings (sensor frame) from
            ``wrench_bias_at`` s on, after the bias was tared (a drift); ``wrench_bias_torque``
            (3,) N·m likewise.
        wrench_arms: which wrists the wrench faults hit: ``both``, ``left`` or ``right``.
        frame_drop: numbers (1, 2, … in the order taken) of the camera frames lost (they
            arrive black, with no valid depth); ``frame_drop_rate`` the probability that any
            other frame is lost (seeded by the run's seed).
        depth_invalid: numbers of the frames whose depth is all invalid (0); the colour image
            is kept; ``depth_invalid_rate`` likewise a probability per frame.
        operator_delay: s from the request for help to the operator's grasp (None: the
            world's default, 1.5 s): an operator who arrives late.
        operator_never: the operator never comes (asked, nobody answers).
        operator_lets_go_after: s of guiding after which the operator lets go, wherever the
            tool is (None: the world's default patience, 40 s).
    """

    cut_miss: NonNegative = 0.0
    cut_miss_count: Annotated[int, Field(ge=0, le=10)] = 0
    wrench_noise: NonNegative = 0.0
    wrench_noise_torque: NonNegative = 0.0
    wrench_noise_start: NonNegative = 0.0
    wrench_noise_duration: NonNegative = 0.0
    wrench_noise_period: NonNegative = 0.0
    wrench_nan_at: NonNegative | None = None
    wrench_nan_ticks: Annotated[int, Field(ge=1, le=100_000)] = 1
    wrench_bias: tuple[Finite, Finite, Finite] = (0.0, 0.0, 0.0)
    wrench_bias_torque: tuple[Finite, Finite, Finite] = (0.0, 0.0, 0.0)
    wrench_bias_at: NonNegative = 0.0
    wrench_arms: Literal["both", "left", "right"] = "both"
    frame_drop: tuple[Annotated[int, Field(ge=1)], ...] = ()
    frame_drop_rate: Probability = 0.0
    depth_invalid: tuple[Annotated[int, Field(ge=1)], ...] = ()
    depth_invalid_rate: Probability = 0.0
    operator_delay: NonNegative | None = None
    operator_never: bool = False
    operator_lets_go_after: Positive | None = None


class WorldSettings(_Section):
    """Which world the harvest runs in: ``look = "default"`` (the frames the classical
    perception was fitted on) or ``"vineyard"`` (the vineyard row's look and stereo depth,
    :meth:`~vendemmia.world.config.WorldConfig.vineyard`). The physics, the scene and its
    rules are the same in both."""

    look: Literal["default", "vineyard"] = "default"


class HarvestConfig(_Section):
    """Every setting of a harvest (see the module docstring)."""

    release: ReleaseSettings = ReleaseSettings()
    motion: MotionSettings = MotionSettings()
    harvest: HarvestSettings = HarvestSettings()
    record: RecordSettings = RecordSettings()
    faults: FaultSettings = FaultSettings()
    world: WorldSettings = WorldSettings()

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> HarvestConfig:
        """A configuration from plain data; InputError names the first bad field."""
        try:
            return cls.model_validate(values)
        except ValidationError as exc:
            error = exc.errors()[0]
            field = ".".join(str(p) for p in error["loc"]) or "config"
            raise InputError(field, error["msg"]) from None

    @classmethod
    def from_toml(cls, path: str | Path) -> HarvestConfig:
        """Read a TOML file (see the module docstring)."""
        p = Path(path)
        try:
            values = tomllib.loads(p.read_text())
        except OSError as exc:
            raise InputError("config", f"cannot read {p}: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError("config", f"{p} is not valid TOML: {exc}") from None
        return cls.from_mapping(values)

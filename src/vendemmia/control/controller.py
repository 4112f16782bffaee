"""The shared controller: one strict-priority hierarchy per tick (paper Section II-B, III-C).

One module (≈ 440 lines) on purpose: it is the public ``SharedController``, whose input
checks, mode switches and outputs make one class; the tick's arithmetic is in the engines
(``control/engine.py``, ``control/compiled/``) and the tasks (``tasks/``).

Every tick it builds, from the robot's state and the planner's samples,

    box:      joint position limits (CBF, Eq. 9–12) ∩ joint velocity limits — hard
    base:     the tracked base cannot move sideways — hard, eliminated exactly by writing
              the base's (ẋ, ẏ) as one forward speed (see tasks.planar_base)
    level 1:  per arm, Admittance (autonomous, Eq. 24) or Hand-guiding (Eq. 25): 6 rows each
    level 2:  redundancy: head gaze toward a point (when one is given, weighted) and the
              posture toward the nominal configuration (the head's joints left to the gaze)

and solves it lexicographically (Eq. 4) for q̇. The paper's primary task (joint limits) is
the box: with the CBF bounds fitted inside the velocity limits it is always feasible, so it
is held exactly, and its slack is reported as ``box_relaxation``.

What a tick computes is an engine's job (:mod:`vendemmia.control.engine`): the compiled one
by default, or the reference one in NumPy (``engine="reference"``), the code to read next to
the paper; both are built from the same task objects (:class:`~vendemmia.control.hierarchy.
TickTasks`). The controller validates the inputs, keeps the modes, the hold poses and their
re-anchoring, and hands the engine plain float64 arrays.

The controller knows no simulator: it reads the robot's geometry from an MJCF model through
:class:`~vendemmia.robot.Kinematics` and is fed plain arrays. It works for any robot a
:class:`~vendemmia.robot.RobotDescription` describes.

Mode switching (Section III-C). When an arm goes from hand-guiding back to autonomous, its
hold pose is re-anchored at the current TCP pose, so the spring K_P starts relaxed and the
switch injects no energy; an arm given no target holds its anchor. An explicit target is
always obeyed as given: a planner resuming after a switch plans from the current state.

Bad readings. :meth:`SharedController.tick` never raises on sensor data: a NaN, an Inf, a
value beyond ±1e9 (:data:`~vendemmia.validation.PHYSICAL_LIMIT`), something other than real
numbers (booleans, complex numbers, text) or a wrong shape in q, q̇, the wrenches or the gaze
target yields q̇ = 0 and a status naming the field. Targets, modes and configuration are
checked at the API (targets and configuration when they are built, the mappings of targets
and modes on entering the tick) and raise :class:`~vendemmia.InputError` naming the field.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.control.config import ControllerConfig
from vendemmia.control.engine import TickEngine, TickResult
from vendemmia.control.hierarchy import TickTasks
from vendemmia.control.output import ControlOutput, ControlStatus
from vendemmia.control.reference import ReferenceEngine
from vendemmia.errors import ConfigurationError, InputError
from vendemmia.geometry import matrix_to_quat
from vendemmia.hqp import HierarchicalSolver, Level
from vendemmia.robot.description import RobotDescription
from vendemmia.robot.kinematics import Kinematics, Pose
from vendemmia.tasks.admittance import AdmittanceTask
from vendemmia.tasks.gaze import GazeTask
from vendemmia.tasks.hand_guiding import HandGuidingTask
from vendemmia.tasks.joint_limits import JointLimitsTask
from vendemmia.tasks.planar_base import PlanarBaseTask
from vendemmia.tasks.posture import PostureTask
from vendemmia.tasks.rows import VelocityBox
from vendemmia.types import ArmMode, EndEffectorTarget
from vendemmia.validation import PHYSICAL_LIMIT, FloatArray, as_vector, holds_real_numbers

__all__ = ["ENGINES", "SharedController"]

#: The tick engines a controller can run (see vendemmia.control.engine).
ENGINES = ("compiled", "reference")
_BAD_READING = f"contains NaN or Inf, or a value beyond ±{PHYSICAL_LIMIT:g}"
_F64 = np.dtype(np.float64)
# Module constants: an Enum member looked up on its class costs 10× a global (0.15 µs).
_AUTONOMOUS = ArmMode.AUTONOMOUS
_HAND_GUIDING = ArmMode.HAND_GUIDING


def _as_reading(field: str, value: object, shape: tuple[int, ...]) -> FloatArray | str:
    """``value`` as a float64 array of ``shape`` (itself when it is one already), or why it
    cannot be used. Only real numbers are readings (not booleans, complex numbers, text or
    other objects). Finiteness and magnitude are left to the engine, which checks them in
    the same pass as the rows."""
    if isinstance(value, np.ndarray) and value.dtype == _F64 and value.shape == shape:
        return value
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        return f"{field}: not numeric"
    if not holds_real_numbers(array):
        return f"{field}: not real numbers (got {array.dtype})"
    if array.shape != shape:
        return f"{field}: expected shape {shape}, got {array.shape}"
    converted = np.empty(shape)
    try:
        np.copyto(converted, array, casting="unsafe")  # integers: exact below 2⁵³
    except OverflowError:  # a Python integer beyond any float
        return f"{field}: a value beyond ±{PHYSICAL_LIMIT:g}"
    return converted


def _bounded(array: FloatArray) -> bool:
    """Every entry finite and within ±PHYSICAL_LIMIT (the engines' test)."""
    return bool(np.all(np.abs(array) <= PHYSICAL_LIMIT))


def _load_compiled_engine() -> type:
    """The compiled engine's class (importing it loads MuJoCo's C library)."""
    from vendemmia.control.compiled import CompiledEngine

    return CompiledEngine


def _compiled_engine(tasks: TickTasks, solver: HierarchicalSolver) -> TickEngine | None:
    """The compiled engine, or None (with a warning) where it cannot run: it calls MuJoCo's
    C library from compiled code, and needs to find that library."""
    try:
        engine_class = _load_compiled_engine()
    except ConfigurationError as error:
        warnings.warn(f"the compiled control engine cannot run here ({error}); the reference "
                      "engine runs instead (4–7× slower)", RuntimeWarning, stacklevel=3)
        return None
    return engine_class(tasks, solver)  # type: ignore[no-any-return]


class SharedController:
    """Strict-priority velocity controller with admittance and hand-guiding (Sections II–III).

    Args:
        model: an MJCF model of the robot (only read; the controller keeps its own MjData).
        description: which joints and sites to use.
        config: gains and period.
        velocity_limits: optional joint velocity limits (rad/s or m/s, symmetric): one per
            joint, or a mapping of joint name to limit for the joints whose MJCF actuators
            give none (position actuators, velocity actuators without ``ctrlrange``); the
            others are read from their velocity actuators (see
            :class:`~vendemmia.robot.Kinematics`).
        engine: ``"compiled"`` (default; the reference engine, with a warning, where MuJoCo's
            library cannot be found) or ``"reference"`` (see :mod:`vendemmia.control.engine`).

    The compiled engine takes the gains, the limits and the posture's nominal configuration
    at construction. A controller cannot be copied or pickled: build one per process.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        description: RobotDescription,
        config: ControllerConfig | None = None,
        velocity_limits: ArrayLike | Mapping[str, float] | None = None,
        *,
        engine: str = "compiled",
    ) -> None:
        if config is not None and not isinstance(config, ControllerConfig):
            raise InputError("config", f"expected a ControllerConfig, got {type(config).__name__}")
        if not isinstance(description, RobotDescription):
            raise InputError("description",
                             f"expected a RobotDescription, got {type(description).__name__}")
        if engine not in ENGINES:
            raise InputError("engine", f"expected one of {ENGINES}, got {engine!r}")
        self.config = config if config is not None else ControllerConfig()
        self.description = description
        self.kinematics = Kinematics(model, description, velocity_limits)
        self.n = self.kinematics.n
        self.arm_names = tuple(arm.name for arm in description.arms)
        self.tasks = TickTasks(self.kinematics, self.config)
        # The tick's rows are gains times Jacobians (and the base's posture rows, which
        # shrink with sin θ): their spread is benign, and equilibrating the levels that
        # spread would double the cost of the ticks the DAQP cascade solves.
        self.solver = HierarchicalSolver(self.tasks.n_u, equilibrate=False)
        chosen = _compiled_engine(self.tasks, self.solver) if engine == "compiled" else None
        self.engine: TickEngine = chosen or ReferenceEngine(self.tasks, self.solver)
        self.engine_name = "compiled" if chosen is not None else "reference"
        self._modes: dict[str, ArmMode] = dict.fromkeys(self.arm_names, ArmMode.AUTONOMOUS)
        self._hold: dict[str, EndEffectorTarget | None] = dict.fromkeys(self.arm_names)
        self._last_target: dict[str, EndEffectorTarget | None] = dict.fromkeys(self.arm_names)
        self._initialised = False
        self.engine.warm_up(self.kinematics.nominal_posture)

    # ------------------------------------------------------------------ the tasks
    @property
    def joint_limits(self) -> JointLimitsTask:
        """The box's task (Eq. 9–12)."""
        return self.tasks.joint_limits

    @property
    def admittance(self) -> AdmittanceTask:
        """The autonomous arms' task (Eq. 24)."""
        return self.tasks.admittance

    @property
    def hand_guiding(self) -> HandGuidingTask:
        """The hand-guided arms' task (Eq. 25)."""
        return self.tasks.hand_guiding

    @property
    def posture(self) -> PostureTask:
        """The redundancy level's posture task."""
        return self.tasks.posture

    @property
    def gaze(self) -> GazeTask:
        """The redundancy level's gaze task."""
        return self.tasks.gaze

    @property
    def base(self) -> PlanarBaseTask | None:
        """The tracked base's task, or None."""
        return self.tasks.base

    @property
    def last_problem(self) -> tuple[tuple[Level, ...], VelocityBox] | None:
        """A copy of the hierarchy and box of the last solved tick, on the solver's variable
        (for benchmarks and diagnostics); None before the first one."""
        return self.engine.last_problem

    # ------------------------------------------------------------------ state
    @property
    def modes(self) -> dict[str, ArmMode]:
        """Current mode of every arm."""
        return dict(self._modes)

    def reset(self, q: ArrayLike) -> None:
        """Start from configuration ``q``: arms autonomous, holding their current poses."""
        q_checked = as_vector("q", q, self.n)
        self.kinematics.update_unchecked(q_checked)
        for name, pose in zip(self.arm_names, self.kinematics.tcp_poses(), strict=True):
            self._hold[name] = self._hold_target(pose)
            self._last_target[name] = None
            self._modes[name] = ArmMode.AUTONOMOUS
        self.engine.forget_motion()
        self._initialised = True

    def hold_pose(self, arm: str) -> EndEffectorTarget | None:
        """The pose arm ``arm`` holds when it is given no target."""
        return self._hold[self._arm_name(arm)]

    @staticmethod
    def _hold_target(pose: Pose) -> EndEffectorTarget:
        return EndEffectorTarget.hold(pose.position, matrix_to_quat(pose.rotation))

    def _arm_name(self, arm: str) -> str:
        if arm not in self._modes:
            raise InputError("arm", f"no arm named {arm!r} (have {list(self.arm_names)})")
        return arm

    # ------------------------------------------------------------------ tick
    def tick(
        self,
        q: ArrayLike,
        qdot: ArrayLike | None = None,
        wrenches: ArrayLike | None = None,
        targets: Mapping[str, EndEffectorTarget | None] | None = None,
        modes: Mapping[str, ArmMode] | None = None,
        gaze_target: ArrayLike | None = None,
        *,
        strict: bool = False,
    ) -> ControlOutput:
        """Compute one joint-velocity command.

        Args:
            q: joint positions (rad or m), controlled-joint order.
            qdot: measured joint velocities, giving v_p = J(q) q̇ in Eq. 20; by default v_p
                is the TCP twist commanded at the previous tick, J(q_{k−1}) q̇_{k−1}, which
                is exact for a plant that follows its velocity commands.
            wrenches: per arm, h = [f; μ] the wrench the robot exerts on the environment
                (N, N·m), world frame, about the TCP; shape (arms, 6). Default: zero.
            targets: per arm name, the planner's sample, or None to hold the current anchor.
            modes: per arm name, the control mode; arms not named keep their mode.
            gaze_target: a world point (m) for the head camera to look at, or None.
            strict: raise :class:`~vendemmia.InputError` on a malformed reading instead of
                returning the safe stop (for callers outside the running loop).

        Raises:
            InputError: unknown arm names, or a target or mode of the wrong type; with
                ``strict``, also a malformed reading.
        """
        self._check_mappings(targets, modes)
        readings = self._readings(q, qdot, wrenches, gaze_target)
        if isinstance(readings, str):
            if strict:
                field, _, message = readings.partition(": ")
                raise InputError(field, message)
            return self._reject(readings, modes)
        q_array, qdot_array, wrench_array, gaze_array = readings
        returning = self._returning(modes)
        if not self._initialised or returning:
            if not _bounded(q_array):
                return self._bad_reading("q", strict, modes)
            if not self._initialised:
                self.reset(q_array)
        if modes is not None:
            self._switch_modes(modes, returning, q_array)
        arm_modes = [self._modes[name] for name in self.arm_names]
        arm_targets = [None if mode is _HAND_GUIDING
                       else self._target(name, None if targets is None else targets.get(name))
                       for name, mode in zip(self.arm_names, arm_modes, strict=True)]
        result = self.engine.tick(q_array, qdot_array, wrench_array, arm_targets, arm_modes,
                                  gaze_array)
        return self._output(result, strict, modes)

    def _check_mappings(self, targets: Mapping[str, EndEffectorTarget | None] | None,
                        modes: Mapping[str, ArmMode] | None) -> None:
        """Raise InputError unless ``targets`` and ``modes`` map known arms to a target (or
        None) and a mode."""
        if modes is not None:
            if not isinstance(modes, Mapping):
                raise InputError("modes", "expected a mapping of arm name to ArmMode, got "
                                 f"{type(modes).__name__}")
            for name, mode in modes.items():
                if name not in self._modes:
                    raise InputError("modes", f"no arm named {name!r}")
                if not isinstance(mode, ArmMode):
                    raise InputError(f"modes[{name!r}]", f"expected an ArmMode, got {mode!r}")
        if targets is not None:
            if not isinstance(targets, Mapping):
                raise InputError("targets", "expected a mapping of arm name to "
                                 f"EndEffectorTarget or None, got {type(targets).__name__}")
            for name, target in targets.items():
                if name not in self._modes:
                    raise InputError("targets", f"no arm named {name!r}")
                if target is not None and not isinstance(target, EndEffectorTarget):
                    raise InputError(f"targets[{name!r}]", "expected an EndEffectorTarget")

    def _readings(self, q: object, qdot: object, wrenches: object, gaze_target: object,
                  ) -> tuple[FloatArray, FloatArray | None, FloatArray, FloatArray | None] | str:
        """The readings as float64 arrays of their shapes, or why the first bad one is bad."""
        n, arms = self.n, len(self.arm_names)
        q_array = _as_reading("q", q, (n,))
        if isinstance(q_array, str):
            return q_array
        qdot_array = None if qdot is None else _as_reading("qdot", qdot, (n,))
        if isinstance(qdot_array, str):
            return qdot_array
        wrench_array = (np.zeros((arms, 6)) if wrenches is None
                        else _as_reading("wrenches", wrenches, (arms, 6)))
        if isinstance(wrench_array, str):
            return wrench_array
        gaze_array = None if gaze_target is None else _as_reading("gaze_target", gaze_target,
                                                                  (3,))
        if isinstance(gaze_array, str):
            return gaze_array
        if gaze_array is not None and self.tasks.head_site is None and not _bounded(gaze_array):
            return f"gaze_target: {_BAD_READING}"  # (no camera: no engine looks at it)
        return q_array, qdot_array, wrench_array, gaze_array

    def _returning(self, modes: Mapping[str, ArmMode] | None) -> list[str]:
        """The arms that ``modes`` brings back from hand-guiding to autonomous."""
        if modes is None:
            return []
        return [name for name, mode in modes.items()
                if mode is _AUTONOMOUS and self._modes[name] is _HAND_GUIDING]

    def _switch_modes(self, modes: Mapping[str, ArmMode], returning: list[str],
                      q: FloatArray) -> None:
        """Apply ``modes``; the arms ``returning`` to autonomous are re-anchored at their TCP
        poses at ``q`` (finite), so their springs K_P start relaxed (Section III-C)."""
        if returning:
            kin = self.kinematics
            kin.update_unchecked(q)
            for name in returning:
                pose = kin.site_pose(int(kin.tcp_site_ids[self.arm_names.index(name)]))
                self._hold[name] = self._hold_target(pose)
                self._last_target[name] = None
        self._modes.update(modes)

    def _target(self, name: str, given: EndEffectorTarget | None) -> EndEffectorTarget:
        """The target of an autonomous arm this tick: the one given, else the planner's last
        one held still, else its hold pose."""
        if given is not None:
            self._last_target[name] = given
            return given
        last = self._last_target[name]
        if last is not None:
            # The planner stopped sending samples: hold its last pose, motionless.
            self._hold[name] = EndEffectorTarget.hold(last.position, last.orientation)
            self._last_target[name] = None
        hold = self._hold[name]
        if hold is None:  # pragma: no cover - reset() always sets it
            raise ConfigurationError("controller: reset() was not called")
        return hold

    def _output(self, result: TickResult, strict: bool,
                modes: Mapping[str, ArmMode] | None) -> ControlOutput:
        """The engine's result as the controller's output."""
        if result.bad_field == "hierarchy":
            return self._reject("hierarchy: a task row is not finite", modes)
        if result.bad_field:
            return self._bad_reading(result.bad_field, strict, modes)
        assert result.hqp is not None
        failed = result.hqp.failed_levels
        return ControlOutput(  # qdot, status, reason, modes, poses, twists, relaxation, hqp
            result.qdot,
            ControlStatus.DEGRADED if failed else ControlStatus.OK,
            f"solver failed at level(s) {', '.join(failed)}" if failed else "",
            self._modes.copy(),
            result.tcp_pose_array,
            result.tcp_twists,
            result.box_relaxation,
            result.hqp,
        )

    def _bad_reading(
        self, field: str, strict: bool, modes: Mapping[str, ArmMode] | None
    ) -> ControlOutput:
        if strict:
            raise InputError(field, _BAD_READING)
        return self._reject(f"{field}: {_BAD_READING}", modes)

    def _reject(self, reason: str, modes: Mapping[str, ArmMode] | None) -> ControlOutput:
        if modes is not None:
            self._modes.update(modes)
        self.engine.forget_motion()
        return ControlOutput(
            qdot=np.zeros(self.n),
            status=ControlStatus.INPUT_REJECTED,
            reason=reason,
            modes=dict(self._modes),
            tcp_pose_array=np.zeros((0, 12)),
            tcp_twists=np.zeros((len(self.arm_names), 6)),
            box_relaxation=0.0,
            hqp=None,
        )

    def tcp_poses(self, q: ArrayLike) -> tuple[Pose, ...]:
        """TCP poses at configuration ``q`` (validated)."""
        self.kinematics.update(q)
        return self.kinematics.tcp_poses()

    def __copy__(self) -> None:
        raise TypeError("a SharedController cannot be copied: build a new one")

    def __deepcopy__(self, memo: object) -> None:
        raise TypeError("a SharedController cannot be copied: build a new one")

    def __reduce_ex__(self, protocol: object) -> None:  # type: ignore[override]
        raise TypeError("a SharedController cannot be pickled: build a new one")

"""The shared controller: one strict-priority hierarchy per tick (paper Section II-B, III-C).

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

from collections.abc import Mapping
from time import perf_counter

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.address_table import HoldsAddresses
from vendemmia.control.assembly import BAD_READING_FIELDS, BASE_NONE, command_from_solution
from vendemmia.control.config import ControllerConfig
from vendemmia.control.output import ControlOutput, ControlStatus
from vendemmia.control.tick_table import CERTIFIED_OUT, TickTable, run_tick
from vendemmia.errors import ConfigurationError, InputError
from vendemmia.geometry import matrix_to_quat
from vendemmia.hqp import HierarchicalSolver, HqpResult, Level, LevelStatus
from vendemmia.hqp.solver import CheckBuffers
from vendemmia.robot.description import RobotDescription
from vendemmia.robot.kinematics import Kinematics, Pose
from vendemmia.tasks.admittance import AdmittanceTask
from vendemmia.tasks.gaze import GazeTask
from vendemmia.tasks.hand_guiding import HandGuidingTask
from vendemmia.tasks.joint_limits import JointLimitsTask
from vendemmia.tasks.planar_base import PlanarBaseTask
from vendemmia.tasks.posture import PostureTask
from vendemmia.tasks.rows import VelocityBox
from vendemmia.types import TARGET_SIZE, ArmMode, EndEffectorTarget
from vendemmia.validation import PHYSICAL_LIMIT, FloatArray, as_vector, holds_real_numbers

_HAND_GUIDING = ArmMode.HAND_GUIDING
_AUTONOMOUS = ArmMode.AUTONOMOUS
_FAILED = LevelStatus.SOLVER_FAILED
_OK = ControlStatus.OK
_DEGRADED = ControlStatus.DEGRADED
_LEVEL_NAMES = ("interaction", "redundancy")
_F64 = np.dtype(np.float64)
_BAD_READING = f"contains NaN or Inf, or a value beyond ±{PHYSICAL_LIMIT:g}"
_new_tuple = tuple.__new__


def _read_into(field: str, value: object, buffer: FloatArray) -> str | None:
    """Copy the reading ``value`` into ``buffer`` (float64, its shape); return why it cannot
    be used, or None. Only real numbers are readings (not booleans, complex numbers, text
    or other objects). Finiteness and magnitude are checked by the compiled tick, in the
    same pass as the rows."""
    if value.__class__ is np.ndarray:
        if value.dtype is _F64 and value.shape == buffer.shape:  # type: ignore[attr-defined]
            buffer[...] = value  # (the common case, cheaper than copyto)
            return None
        array = value
    else:
        try:
            array = np.asarray(value)
        except (TypeError, ValueError):
            return f"{field}: not numeric"
    if not holds_real_numbers(array):  # type: ignore[arg-type]
        return f"{field}: not real numbers (got {array.dtype})"  # type: ignore[attr-defined]
    if array.shape != buffer.shape:  # type: ignore[attr-defined]
        return f"{field}: expected shape {buffer.shape}, got {array.shape}"  # type: ignore[attr-defined]
    try:
        np.copyto(buffer, array, casting="unsafe")  # integers: exact below 2⁵³, bounded after
    except OverflowError:  # a Python integer beyond any float
        return f"{field}: a value beyond ±{PHYSICAL_LIMIT:g}"
    return None


def _bounded(array: FloatArray) -> bool:
    """Every entry finite and within ±PHYSICAL_LIMIT (the compiled tick's test)."""
    return bool(np.all(np.abs(array) <= PHYSICAL_LIMIT))


class SharedController(HoldsAddresses):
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

    The gains, the limits and the posture's nominal configuration are taken at construction
    (the compiled tick keeps them in its own buffers). A controller cannot be copied or
    pickled: build one per process.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        description: RobotDescription,
        config: ControllerConfig | None = None,
        velocity_limits: ArrayLike | Mapping[str, float] | None = None,
    ) -> None:
        if config is not None and not isinstance(config, ControllerConfig):
            raise InputError("config", f"expected a ControllerConfig, got {type(config).__name__}")
        if not isinstance(description, RobotDescription):
            raise InputError("description",
                             f"expected a RobotDescription, got {type(description).__name__}")
        self.config = config if config is not None else ControllerConfig()
        self.description = description
        self.kinematics = Kinematics(model, description, velocity_limits)
        kin = self.kinematics
        self.n = kin.n
        self.arm_names = tuple(arm.name for arm in description.arms)
        cfg = self.config
        self.joint_limits = JointLimitsTask(kin.limits, cfg.dt, cfg.cbf_gain)
        self.admittance = AdmittanceTask(cfg.dt, cfg.gains)
        self.hand_guiding = HandGuidingTask(cfg.dt, cfg.gains)
        self.posture = PostureTask(kin.nominal_posture, kin.limits, cfg.posture_gain)
        self.gaze = GazeTask(cfg.gaze_gain)
        self.base: PlanarBaseTask | None = None
        if description.tracked_base is not None:  # (a holonomic base needs no task)
            x, y, yaw = (description.joints.index(j) for j in description.tracked_base)
            self.base = PlanarBaseTask(self.n, x, y, yaw)
        n, arms = self.n, len(self.arm_names)
        if self.base is not None:
            base = self.base
            self._base = np.array(
                [base.x_index, base.y_index, base.yaw_index, base.forward_index], dtype=np.int64
            )
            self._kept = base.kept
        else:
            self._base = np.array([BASE_NONE, 0, 0, 0], dtype=np.int64)
            self._kept = np.arange(n, dtype=np.int64)
        n_u = len(self._kept)
        # The tick's rows are gains times Jacobians (and the base's posture rows, which
        # shrink with sin θ): their spread is benign, and equilibrating the levels that
        # spread would double the cost of the ticks the DAQP cascade solves.
        self.solver = HierarchicalSolver(n_u, equilibrate=False)
        self._posture_rows_with_gaze = np.flatnonzero(~self._head_only_joints()).astype(np.int64)
        self._head_site = -1 if kin.head_camera_site_id is None else kin.head_camera_site_id
        # Constant inputs of the compiled assembly (see control.assembly), read once from the
        # task objects: the gains, the limits and the posture's nominal configuration are
        # those at construction (change the gains through ControllerConfig, not the tasks).
        adm = self.admittance
        g = adm.gains
        self._gain_rows = np.array([g.mass, adm.inertia_rate, g.damping, g.stiffness,
                                    adm.row_scale])
        lim = kin.limits
        self._limit_rows = np.array([lim.position_lower, lim.position_upper,
                                     lim.velocity_lower, lim.velocity_upper,
                                     self.joint_limits.gain])
        self._scalars = np.array([self.posture.gain, self.gaze.gain, cfg.gaze_weight])
        # Buffers the assembly writes into.
        self._jacobian = np.zeros((6 * arms, n))
        self._q_rows = np.zeros((2 + n, n))
        self._rows = np.zeros((6 * arms + 2 + n, n_u))
        self._row_targets = np.zeros(6 * arms + 2 + n)
        self._box = np.zeros((5, n))
        self._lower_u, self._upper_u = self._box[0, :n_u], self._box[1, :n_u]
        self._packed_targets = np.zeros((arms, TARGET_SIZE))
        self._packed_from: list[EndEffectorTarget | None] = [None] * arms
        self._hand_guided = np.zeros(arms, dtype=np.int8)
        self._offsets = np.array([0, 6 * arms, 6 * arms], dtype=np.int64)
        # The readings and results of the compiled tick, at fixed addresses (tick_table).
        self._q = np.zeros(n)
        self._qdot = np.zeros(n)
        self._wrenches = np.zeros((arms, 6))
        self._gaze = np.zeros(3)
        self._previous_twists = np.zeros((arms, 6))  # commanded at the previous tick
        self._measured_twists = np.zeros((arms, 6))  # J(q) q̇ from a measured q̇
        # The compiled tick's results, in one block copied out once per tick: q̇ (n), the
        # TCP twists (arms × 6), the TCP poses (arms × 12), the largest CBF relaxation.
        self._results = np.zeros(n + 18 * arms + 1)
        ends = np.cumsum([n, 6 * arms, 12 * arms, 1]).tolist()
        self._result_parts = (slice(0, ends[0]), slice(ends[0], ends[1]),
                              slice(ends[1], ends[2]))
        self._arms_by_6 = (arms, 6)
        self._arms_by_12 = (arms, 12)
        self._qdot_command = self._results[:ends[0]]
        self._twists = self._results[ends[0]:ends[1]].reshape(arms, 6)
        self._poses = self._results[ends[1]:ends[2]].reshape(arms, 12)
        self._relaxation = self._results[ends[2]:]
        self._bounded = self.posture.pulled.astype(np.int8)
        self._table: TickTable | None = None
        self._table_check: CheckBuffers | None = None
        self._table_layout: tuple[bool, bool] | None = None  # (q̇ measured, gaze) set in it
        self._modes: dict[str, ArmMode] = dict.fromkeys(self.arm_names, ArmMode.AUTONOMOUS)
        self._hold: dict[str, EndEffectorTarget | None] = dict.fromkeys(self.arm_names)
        self._last_target: dict[str, EndEffectorTarget | None] = dict.fromkeys(self.arm_names)
        self._initialised = False
        self._settled = False  # every arm's target packed and unchanged since (see tick)
        self._solved = False
        self._warm_up()

    def _warm_up(self) -> None:
        """Run two ticks at the nominal posture and forget them: the compiled kernels load
        (or compile, the first time on a machine) here rather than in the first real tick."""
        nominal = self.kinematics.nominal_posture
        self.tick(nominal)
        self.tick(nominal)
        # And the path of a tick the check leaves to the DAQP cascade.
        self._solve_with_daqp(int(self._offsets[2]))
        self.solver.reset()
        self._initialised = False
        self._solved = False
        self._previous_twists.fill(0.0)

    def _tick_table(self, check: CheckBuffers) -> TickTable:
        """A new table of the compiled tick's buffers, with the solver's check buffers
        ``check`` (made anew when those are replaced, after ``solver.reset()``)."""
        kin = self.kinematics
        buffers = {
            "q": self._q, "qpos": kin.qpos, "qpos_index": kin.qpos_index,
            "jacobian_sites": kin.jacobian_sites, "jacobians": kin.jacobians,
            "dof_index": kin.dof_index, "site_xpos": kin.site_xpos,
            "site_xmat": kin.site_xmat, "tcp_sites": kin.tcp_site_ids,
            "wrenches": self._wrenches, "qdot": self._qdot,
            # v_p of Eq. 20: the previous command's twists, or J q̇ from a measured q̇.
            "previous_twists": (self._previous_twists, self._measured_twists),
            "hand_guided": self._hand_guided,
            "targets": self._packed_targets, "gaze_target": self._gaze,
            "gains": self._gain_rows, "limits": self._limit_rows,
            "nominal": self.posture.nominal, "bounded": self._bounded,
            "posture_rows": self._posture_rows_with_gaze, "scalars": self._scalars,
            "base": self._base, "kept": self._kept, "jacobian": self._jacobian,
            "q_rows": self._q_rows, "rows": self._rows, "row_targets": self._row_targets,
            "box": self._box, "poses": self._poses, "relaxation": self._relaxation,
            "offsets": self._offsets,
            "box_lower": check.box_lower, "box_upper": check.box_upper,
            "guess": check.guess, "x_levels": check.x_levels, "norms2": check.norms2,
            "qdot_command": self._qdot_command, "twists": self._twists,
        }
        self._table = TickTable(buffers, kin.model, kin.data, self._head_site)
        self._table_check = check
        self._table_layout = None
        return self._table

    @property
    def last_problem(self) -> tuple[tuple[Level, ...], VelocityBox] | None:
        """A copy of the hierarchy and box of the last solved tick, on the solver's variable
        (for benchmarks and diagnostics); None before the first one."""
        if not self._solved:
            return None
        n_u = len(self._kept)
        levels = tuple(
            Level(name, eq_matrix=self._rows[a:b].copy(), eq_target=self._row_targets[a:b].copy())
            for name, a, b in zip(_LEVEL_NAMES, self._offsets[:-1], self._offsets[1:],
                                  strict=True)
        )
        box = self._box
        return levels, VelocityBox(box[0, :n_u].copy(), box[1, :n_u].copy(), box[4].copy())

    def _head_only_joints(self) -> np.ndarray:
        """Joints that move the head camera but no end-effector (the head's pan and tilt)."""
        kin = self.kinematics
        if kin.head_camera_site_id is None:
            return np.zeros(self.n, dtype=bool)
        kin.update_unchecked(kin.nominal_posture)
        camera = np.abs(kin.site_jacobian(kin.head_camera_site_id)).sum(axis=0) > 1e-9
        tools = np.abs(kin.tcp_jacobian()).sum(axis=0) > 1e-9
        return camera & ~tools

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
        self._previous_twists.fill(0.0)
        self._initialised = True
        self._settled = False  # new anchors to pack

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
        if modes is not None:
            if not isinstance(modes, Mapping):
                raise InputError("modes", "expected a mapping of arm name to ArmMode, got "
                                 f"{type(modes).__name__}")
            for name, mode in modes.items():
                if name not in self._modes:
                    raise InputError("modes", f"no arm named {name!r}")
                if mode.__class__ is not ArmMode:
                    raise InputError(f"modes[{name!r}]", f"expected an ArmMode, got {mode!r}")
        if targets is not None:
            if not isinstance(targets, Mapping):
                raise InputError("targets", "expected a mapping of arm name to "
                                 f"EndEffectorTarget or None, got {type(targets).__name__}")
            for name, target in targets.items():
                if name not in self._modes:
                    raise InputError("targets", f"no arm named {name!r}")
                if target is not None and target.__class__ is not EndEffectorTarget:
                    raise InputError(f"targets[{name!r}]", "expected an EndEffectorTarget")

        # The readings go straight into the compiled tick's buffers.
        q_array = self._q
        problem = _read_into("q", q, q_array)
        if problem is None and qdot is not None:
            problem = _read_into("qdot", qdot, self._qdot)
        if problem is None:
            if wrenches is None:
                self._wrenches.fill(0.0)
            else:
                problem = _read_into("wrenches", wrenches, self._wrenches)
        if problem is None and gaze_target is not None:
            problem = _read_into("gaze_target", gaze_target, self._gaze)
            if problem is None and self._head_site < 0 and not _bounded(self._gaze):
                # No camera to point: the compiled pass never sees the point, check it here.
                problem = f"gaze_target: {_BAD_READING}"
        if problem is not None:
            if strict:
                field, _, message = problem.partition(": ")
                raise InputError(field, message)
            return self._reject(problem, modes)

        kin = self.kinematics
        if not self._initialised:
            if not _bounded(q_array):
                return self._bad_reading("q", strict, modes)
            self.reset(q_array)

        # Mode changes: re-anchor an arm that comes back to autonomous at its current pose.
        if modes is not None:
            returning = [name for name, mode in modes.items()
                         if mode is _AUTONOMOUS and self._modes[name] is _HAND_GUIDING]
            if returning:
                if not _bounded(q_array):
                    return self._bad_reading("q", strict, modes)
                kin.update_unchecked(q_array)
            for name in returning:
                pose = kin.site_pose(int(kin.tcp_site_ids[self.arm_names.index(name)]))
                self._hold[name] = self._hold_target(pose)
                self._last_target[name] = None
            self._modes.update(modes)
        if targets is not None or modes is not None:
            self._settled = False
        for k, name in enumerate(() if self._settled else self.arm_names):
            hand_guided = self._modes[name] is _HAND_GUIDING
            self._hand_guided[k] = hand_guided
            if hand_guided:
                continue
            target = None if targets is None else targets.get(name)
            if target is not None:
                self._last_target[name] = target
            elif self._last_target[name] is None:  # (most ticks: holding the anchor)
                target = self._hold[name]
            if target is None:
                target = self._resolve_target(name)
            if target is not self._packed_from[k]:  # targets are immutable: same object,
                self._packed_targets[k] = target.packed  # same numbers
                self._packed_from[k] = target
        # With no targets and no modes, every arm now holds its anchor, packed: the next such
        # tick has nothing to do here.
        self._settled = targets is None and modes is None

        # v_p of Eq. 20: J(q) q̇ from the measured q̇, else the twist commanded at the previous
        # tick, J(q_{k-1}) q̇_{k-1}, exact for a plant that follows its velocity commands.
        solver = self.solver
        table = self._table
        check = solver.check_buffers(len(_LEVEL_NAMES))
        if table is None or check is not self._table_check:
            table = self._tick_table(check)
        cells = table.table
        layout = (qdot is not None, gaze_target is not None and self._head_site >= 0)
        if layout != self._table_layout:  # (a tick's inputs are most often those of the last)
            measured, gaze = layout
            table.set_length("qdot", self.n if measured else 0)
            table.use("previous_twists", 1 if measured else 0)
            table.set_length("gaze_target", 3 if gaze else 0)
            self._table_layout = layout
        start = perf_counter()
        m = run_tick(cells, solver.regularization, solver.hold_tolerance)
        elapsed = perf_counter() - start
        if m < 0:
            self._solved = False  # the rows were overwritten: no last problem to show
            field = BAD_READING_FIELDS[m]
            if field == "hierarchy":
                return self._reject("hierarchy: a task row is not finite", modes)
            return self._bad_reading(field, strict, modes)
        self._solved = True
        results = self._results.copy()
        qdot_part, twists_part, poses_part = self._result_parts
        poses = results[poses_part].reshape(self._arms_by_12)
        if cells[CERTIFIED_OUT] == len(_LEVEL_NAMES):
            # The time of the whole compiled tick, shared by the levels: an upper bound.
            result = solver.certified_result(_LEVEL_NAMES, elapsed / len(_LEVEL_NAMES))
            qdot_command = results[qdot_part]
            twists = results[twists_part].reshape(self._arms_by_6)
            failed = ""
        else:
            result, qdot_command, twists = self._solve_with_daqp(m)
            failed = ", ".join(r.name for r in result.levels if r.status is _FAILED)
        self._previous_twists[:] = twists
        return _new_tuple(ControlOutput, (  # (the NamedTuple without its Python __new__)
            qdot_command,
            _DEGRADED if failed else _OK,
            f"solver failed at level(s) {failed}" if failed else "",
            self._modes.copy(),
            poses,
            twists,
            results.item(-1),
            result,
        ))

    def _solve_with_daqp(self, m: int) -> tuple[HqpResult, FloatArray, FloatArray]:
        """The DAQP cascade on the assembled hierarchy (``m`` rows), for a tick the
        active-set check did not settle: the result, q̇ and the TCP twists."""
        result = self.solver.solve_stacked(
            self._rows[:m], self._row_targets[:m], self._offsets, _LEVEL_NAMES,
            self._lower_u, self._upper_u, check=False,
        )
        qdot_command = np.empty(self.n)
        twists = np.empty_like(self._twists)
        command_from_solution(result.x, self._q, self._base, self._kept, self._jacobian,
                              qdot_command, twists)
        return result, qdot_command, twists

    def _resolve_target(self, name: str) -> EndEffectorTarget:
        """The target of an arm given none this tick: its last one, held still, or its
        hold pose."""
        last = self._last_target[name]
        if last is not None:
            # The planner stopped sending samples: hold its last pose, motionless.
            self._hold[name] = EndEffectorTarget.hold(last.position, last.orientation)
            self._last_target[name] = None
        hold = self._hold[name]
        if hold is None:  # pragma: no cover - reset() always sets it
            raise ConfigurationError("controller: reset() was not called")
        return hold

    def _bad_reading(
        self, field: str, strict: bool, modes: Mapping[str, ArmMode] | None
    ) -> ControlOutput:
        if strict:
            raise InputError(field, _BAD_READING)
        return self._reject(f"{field}: {_BAD_READING}", modes)

    def _reject(self, reason: str, modes: Mapping[str, ArmMode] | None) -> ControlOutput:
        if modes is not None:
            self._modes.update(modes)
            self._settled = False
        self._previous_twists.fill(0.0)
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


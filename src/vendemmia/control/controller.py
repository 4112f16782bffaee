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

Bad readings. :meth:`SharedController.tick` never raises on sensor data: a NaN, an Inf or a
wrong shape in q, q̇ or the wrenches yields q̇ = 0 and a status naming the field. Targets and
configuration are validated when they are built, and raise :class:`~vendemmia.InputError`.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.control.config import ControllerConfig
from vendemmia.control.output import ControlOutput, ControlStatus
from vendemmia.errors import ConfigurationError, InputError
from vendemmia.geometry import matrix_to_quat
from vendemmia.hqp import HierarchicalSolver, Level, LevelStatus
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
from vendemmia.validation import as_vector


def _reading_problem(field: str, value: object, shape: tuple[int, ...]) -> str | None:
    """Why a sensor reading cannot be used, or None if it is a finite array of ``shape``."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return f"{field}: not numeric"
    if array.shape != shape:
        return f"{field}: expected shape {shape}, got {array.shape}"
    if not np.isfinite(array).all():
        return f"{field}: contains NaN or Inf"
    return None


class SharedController:
    """Strict-priority velocity controller with admittance and hand-guiding (Sections II–III).

    Args:
        model: an MJCF model of the robot (only read; the controller keeps its own MjData).
        description: which joints and sites to use.
        config: gains and period.
        velocity_limits: optional joint velocity limits; default: from the velocity actuators.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        description: RobotDescription,
        config: ControllerConfig | None = None,
        velocity_limits: ArrayLike | None = None,
    ) -> None:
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
        if description.planar_base is not None:
            x, y, yaw = (description.joints.index(j) for j in description.planar_base)
            self.base = PlanarBaseTask(self.n, x, y, yaw)
        self.solver = HierarchicalSolver(self.n - 1 if self.base is not None else self.n)
        self._posture_rows_with_gaze = np.flatnonzero(~self._head_only_joints())
        self._jacobian = np.zeros((6 * len(self.arm_names), self.n))
        self._gaze_jacobian = np.zeros((6, self.n))
        self._zero_wrenches = np.zeros((len(self.arm_names), 6))
        self._modes: dict[str, ArmMode] = dict.fromkeys(self.arm_names, ArmMode.AUTONOMOUS)
        self._hold: dict[str, EndEffectorTarget | None] = dict.fromkeys(self.arm_names)
        self._last_target: dict[str, EndEffectorTarget | None] = dict.fromkeys(self.arm_names)
        self._previous_twists = np.zeros((len(self.arm_names), 6))
        self._initialised = False
        self.last_problem: tuple[tuple[Level, ...], VelocityBox] | None = None
        """The hierarchy and box of the last solved tick (for benchmarks and diagnostics)."""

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
        self._previous_twists = np.zeros((len(self.arm_names), 6))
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
        if modes is not None:
            for name in modes:
                if name not in self._modes:
                    raise InputError("modes", f"no arm named {name!r}")
            for name, mode in modes.items():
                if not isinstance(mode, ArmMode):
                    raise InputError(f"modes[{name!r}]", f"expected an ArmMode, got {mode!r}")
        if targets is not None:
            for name, target in targets.items():
                if name not in self._modes:
                    raise InputError("targets", f"no arm named {name!r}")
                if target is not None and not isinstance(target, EndEffectorTarget):
                    raise InputError(f"targets[{name!r}]", "expected an EndEffectorTarget")

        n_arms = len(self.arm_names)
        problem = _reading_problem("q", q, (self.n,))
        if problem is None and qdot is not None:
            problem = _reading_problem("qdot", qdot, (self.n,))
        if problem is None and wrenches is not None:
            problem = _reading_problem("wrenches", wrenches, (n_arms, 6))
        if problem is None and gaze_target is not None:
            problem = _reading_problem("gaze_target", gaze_target, (3,))
        if problem is not None:
            if strict:
                field, _, message = problem.partition(": ")
                raise InputError(field, message)
            return self._reject(problem, modes)

        q_array = np.asarray(q, dtype=np.float64)
        h = self._zero_wrenches if wrenches is None else np.asarray(wrenches, dtype=np.float64)

        kin = self.kinematics
        kin.update_unchecked(q_array)
        if not self._initialised:
            self.reset(q_array)
        poses = kin.tcp_poses()
        jacobian = kin.tcp_jacobian(self._jacobian)
        if qdot is None:
            # v_p of Eq. 20: the twist commanded at the previous tick, J(q_{k-1}) q̇_{k-1}.
            previous_twists = self._previous_twists
        else:
            previous_twists = (jacobian @ np.asarray(qdot, dtype=np.float64)).reshape(n_arms, 6)

        # Mode changes: re-anchor an arm that comes back to autonomous at its current pose.
        if modes is not None:
            for name, mode in modes.items():
                if mode is ArmMode.AUTONOMOUS and self._modes[name] is ArmMode.HAND_GUIDING:
                    self._hold[name] = self._hold_target(poses[self.arm_names.index(name)])
                    self._last_target[name] = None
                self._modes[name] = mode

        box = self.joint_limits.box(q_array)
        base = self.base
        yaw = float(q_array[base.yaw_index]) if base is not None else 0.0
        if base is not None:
            lower, upper = base.reduce_box(box.lower, box.upper, yaw)
        else:
            lower, upper = box.lower, box.upper

        arm_matrices = []
        arm_targets = []
        for k, name in enumerate(self.arm_names):
            rows_j = jacobian[6 * k : 6 * k + 6]
            if self._modes[name] is ArmMode.HAND_GUIDING:
                rows = self.hand_guiding.rows(rows_j, previous_twists[k], h[k])
            else:
                target = self._resolve_target(name, targets)
                rows = self.admittance.rows(rows_j, poses[k], previous_twists[k], h[k], target)
            arm_matrices.append(rows.matrix)
            arm_targets.append(rows.target)
        interaction = np.concatenate(arm_matrices)
        if base is not None:
            interaction = base.reduce_matrix(interaction, yaw)
        levels = [
            Level("interaction", eq_matrix=interaction, eq_target=np.concatenate(arm_targets))
        ]

        posture_rows = self.posture.rows(q_array)
        redundancy_matrix, redundancy_target = posture_rows.matrix, posture_rows.target
        if gaze_target is not None and kin.head_camera_site_id is not None:
            site = kin.head_camera_site_id
            gaze_rows = self.gaze.rows(
                kin.site_jacobian(site, self._gaze_jacobian),
                kin.site_pose(site),
                np.asarray(gaze_target, dtype=np.float64),
            )
            # The head's own joints leave the posture task to the gaze (no conflict there);
            # the gaze outweighs the posture on the joints they share (torso, base yaw).
            keep = self._posture_rows_with_gaze
            weight = self.config.gaze_weight
            redundancy_matrix = np.concatenate(
                [weight * gaze_rows.matrix, posture_rows.matrix[keep]]
            )
            redundancy_target = np.concatenate(
                [weight * gaze_rows.target, posture_rows.target[keep]]
            )
        if base is not None:
            redundancy_matrix = base.reduce_matrix(redundancy_matrix, yaw)
        levels.append(Level("redundancy", eq_matrix=redundancy_matrix, eq_target=redundancy_target))

        self.last_problem = (tuple(levels), VelocityBox(lower, upper, box.relaxation))
        result = self.solver.solve(levels, lower, upper)
        u = np.minimum(np.maximum(result.x, lower), upper)
        qdot_command = base.expand(u, yaw) if base is not None else u
        failed = [r.name for r in result.levels if r.status is LevelStatus.SOLVER_FAILED]
        status = ControlStatus.DEGRADED if failed else ControlStatus.OK
        reason = f"solver failed at level(s) {', '.join(failed)}" if failed else ""
        twists = (jacobian @ qdot_command).reshape(n_arms, 6)
        self._previous_twists = twists
        return ControlOutput(
            qdot=qdot_command,
            status=status,
            reason=reason,
            modes=dict(self._modes),
            tcp_poses=poses,
            tcp_twists=twists,
            box_relaxation=float(box.relaxation.max()),
            hqp=result,
        )

    def _resolve_target(
        self, name: str, targets: Mapping[str, EndEffectorTarget | None] | None
    ) -> EndEffectorTarget:
        target = None if targets is None else targets.get(name)
        if target is not None:
            self._last_target[name] = target
            return target
        last = self._last_target[name]
        if last is not None:
            # The planner stopped sending samples: hold its last pose, motionless.
            self._hold[name] = EndEffectorTarget.hold(last.position, last.orientation)
            self._last_target[name] = None
        hold = self._hold[name]
        if hold is None:  # pragma: no cover - reset() always sets it
            raise ConfigurationError("controller: reset() was not called")
        return hold

    def _reject(self, reason: str, modes: Mapping[str, ArmMode] | None) -> ControlOutput:
        if modes is not None:
            self._modes.update(modes)
        self._previous_twists = np.zeros((len(self.arm_names), 6))
        return ControlOutput(
            qdot=np.zeros(self.n),
            status=ControlStatus.INPUT_REJECTED,
            reason=reason,
            modes=dict(self._modes),
            tcp_poses=(),
            tcp_twists=np.zeros((len(self.arm_names), 6)),
            box_relaxation=0.0,
            hqp=None,
        )

    def tcp_poses(self, q: ArrayLike) -> tuple[Pose, ...]:
        """TCP poses at configuration ``q`` (validated)."""
        self.kinematics.update(q)
        return self.kinematics.tcp_poses()


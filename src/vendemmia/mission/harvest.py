"""The shared-control harvest loop: world, wrenches, state machine, trajectory, controller.

Every 2 ms tick (:meth:`Harvest.step`): read the world's sensors, turn both wrist readings
into h (:class:`~vendemmia.control.wrench.WrenchBank`), let the current state of the
machine (:mod:`vendemmia.mission.machine`) decide (targets, tools, mode, perception calls),
sample the working arm's trajectory, run the shared controller and step the world with its
command. The mission decides only from what a real robot senses: joint positions, wrist
wrenches, tool openings and camera frames run through perception; the world's ground truth
and events are read only to report what happened (:mod:`vendemmia.mission.report`).

The loop's parts are all in this layer's reach (the mission may use every other layer); the
controller knows no world and the world no mission.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import mujoco
import numpy as np

from vendemmia.control import SharedController
from vendemmia.control.config import ControllerConfig
from vendemmia.control.output import ControlOutput, ControlStatus
from vendemmia.control.wrench import WrenchBank, WrenchProcessor, tool_inertia_from_model
from vendemmia.geometry import matrix_to_quat
from vendemmia.mission.config import HarvestConfig
from vendemmia.mission.faults import FaultInjector, world_config_with_faults
from vendemmia.mission.machine import StateMachine
from vendemmia.mission.motion_plan import ArmMotion
from vendemmia.mission.plan import OBSERVATION_ARM, starts_for_ik, with_arm
from vendemmia.mission.records import Attempt, Observers, TickLog
from vendemmia.mission.speech import Speaker
from vendemmia.mission.steps import Steps
from vendemmia.mission.viewpoint import WristViewPlanner
from vendemmia.perception import Perception
from vendemmia.perception.detector import make_detector
from vendemmia.robot import farming_robot_description, farming_robot_model
from vendemmia.robot.farming_robot import BASE_JOINTS, JOINT_NAMES, TORSO_JOINTS, arm_joint_names
from vendemmia.robot.kinematics import Pose
from vendemmia.types import ArmMode
from vendemmia.validation import FloatArray
from vendemmia.world import reach
from vendemmia.world.simulation import VineyardSim, WorldConfig
from vendemmia.world.state import ALL_OPEN, RobotCommand


def _flags(tools: dict[str, bool]) -> Mapping[str, bool]:
    """The tools' flags for a command (the shared all-open flags when nothing is closed)."""
    return tools if any(tools.values()) else ALL_OPEN


def observation_posture(q: FloatArray) -> FloatArray:
    """``q`` (21,) with both arms in :data:`~vendemmia.mission.plan.OBSERVATION_ARM`."""
    for arm, values in OBSERVATION_ARM.items():
        q = with_arm(q, arm, values)
    return q


# A joint counts as beyond its limit past this (rad or m; rad/s or m/s): the servos are
# compliant, and an operator pushing a joint against its CBF bound moves it by ≈ 0.2 mrad.
LIMIT_SLACK = 1e-3
REACH_POSITION = 0.01  # m, an inverse-kinematics residual this small: the pose is reached
REACH_ORIENTATION = 0.1  # rad
GAZE_TIME_CONSTANT = 0.25  # s, of the filter on the gaze point
SETTLE_TICKS = 50  # ticks at rest at the start, before the wrist sensors' bias is tared
# The controller rejects a malformed reading with q̇ = 0; this many in a row is a safe stop.
MAX_REJECTED_TICKS = 50
# A non-finite wrist reading is dropped (the arm's last good one stands in, as a sensor
# driver holds its last sample): one would otherwise stay in the wrench filter for good.
# This many in a row (50 ms) is a safe stop.
MAX_BAD_READINGS = 25


class Harvest:
    """One harvest in the simulated vineyard (see the module docstring).

    Args:
        scenario: the world's scenario (``visible``, ``wrist``, ``occluded``, ``multi``,
            ``absent``).
        seed: the scene's seed.
        config: the harvest's settings (defaults: the paper's).
        world_config: the world's settings (default: those of ``config.world``'s look).
        controller_config: the controller's settings (defaults: Eq. 27's gains).
        speaker: where requests for help are spoken (default: printed only).
        observers: callbacks for the records.
    """

    def __init__(self, scenario: str = "occluded", seed: int = 0,
                 config: HarvestConfig | None = None, *,
                 world_config: WorldConfig | None = None,
                 controller_config: ControllerConfig | None = None,
                 speaker: Speaker | None = None,
                 observers: Observers | None = None) -> None:
        self.config = config or HarvestConfig()
        if world_config is None and self.config.world.look == "vineyard":
            world_config = WorldConfig.vineyard()
        self.sim = VineyardSim(world_config_with_faults(world_config, self.config.faults),
                               scenario, seed)
        self.sim.reset(scenario, seed, q0=observation_posture(self.sim.state().q))
        model = farming_robot_model()
        self.description = farming_robot_description()
        self.controller = SharedController(model, self.description, controller_config)
        self.arms = self.controller.arm_names
        self.faults = FaultInjector(self.config.faults, seed, self.sim.dt, self.arms)
        self.bank = WrenchBank([
            WrenchProcessor(tool_inertia_from_model(model, arm.ft_site or ""), self.sim.dt)
            for arm in self.description.arms
        ])
        # The learned network on one ONNX Runtime thread: the loop runs beside it.
        self.perception = Perception(make_detector(self.config.harvest.detector, threads=1),
                                     min_score=self.config.harvest.min_score)
        self.viewpoints = WristViewPlanner(model,
                                           distance=self.config.harvest.wrist_view_distance)
        self._ik_data = mujoco.MjData(model)
        self.speaker = speaker or Speaker(None)
        self.observers = observers or Observers()
        self.machine = StateMachine()
        self.attempts: list[Attempt] = []
        self.wrenches = np.zeros((len(self.arms), 6))
        self.state = self.sim.state()
        for _ in range(SETTLE_TICKS):  # at rest before the sensors are tared
            self.state = self.sim.step(RobotCommand.zero())
        self.initial_truth = self.sim.ground_truth()
        self.controller.reset(self.state.q)
        for name, processor in zip(self.arms, self.bank.processors, strict=True):
            reading = self.state.wrist[name]
            processor.calibrate_bias(reading.force, reading.torque,
                                     reading.sensor_to_world[:3, :3])
        self.tcp_poses = np.array([np.concatenate([p.position, p.rotation.ravel()])
                                   for p in self.controller.tcp_poses(self.state.q)])
        self._qpos_addresses = model.jnt_qposadr[[model.joint(n).id for n in JOINT_NAMES]]
        self._torso_body = model.body("torso").id
        # The TCP poses (world) at the start: the arms out of the head camera's view.
        self.observation_poses = [Pose(p[:3].copy(), p[3:12].reshape(3, 3).copy())
                                  for p in self.tcp_poses]
        self._start_torso = self._torso_frame(self.state.q)
        self.motion = ArmMotion(self.config.motion)
        self.grippers = dict.fromkeys(self.arms, False)
        self.scissors = dict.fromkeys(self.arms, False)
        self.modes = dict.fromkeys(self.arms, ArmMode.AUTONOMOUS)
        self.gaze: FloatArray | None = None  # where the steps want the head to look
        self._gaze_command: FloatArray | None = None
        self.stop_reason = ""
        self.rejected_ticks = 0
        self._bad_readings = 0
        self._good_readings = np.array(self.state.wrist.wrenches, dtype=float)  # at rest
        self.joint_limit_violations = 0
        self.max_switch_jump = 0.0
        self.last_twists = np.zeros((len(self.arms), 6))
        self.ticks = 0
        limits = self.controller.kinematics.limits  # (positions, velocities)
        self._bounds = (np.array([limits.position_lower, limits.velocity_lower]) - LIMIT_SLACK,
                        np.array([limits.position_upper, limits.velocity_upper]) + LIMIT_SLACK)
        self._joints = np.empty_like(self._bounds[0])  # this tick's (q, q̇), checked on them
        self.steps = Steps(self)

    # ------------------------------------------------------------------ the loop

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self.state.time

    @property
    def finished(self) -> bool:
        """The machine is in a final state, or the run reached its time limit."""
        return self.machine.finished or self.time >= self.config.harvest.max_sim_time

    def step(self) -> None:
        """One control tick (see the module docstring)."""
        state = self.state
        readings = self._finite(self.faults.wrenches(state.time, state.wrist.wrenches))
        self.bank.process_into(readings, state.wrist.poses, self.tcp_poses, self.wrenches)
        self.steps.run(state)
        arm = self.steps.arm
        wanted = {a: ArmMode.AUTONOMOUS for a in self.arms}
        if arm is not None:
            wanted[arm] = self.machine.mode
        modes = {a: m for a, m in wanted.items() if m is not self.modes[a]} or None
        targets = None
        if arm is not None and self.motion.active:
            targets = {arm: self.motion.sample(state.time)}
        out = self.controller.tick(state.q, wrenches=self.wrenches, targets=targets,
                                   modes=modes, gaze_target=self._smooth_gaze())
        if modes is not None:
            self.modes.update(modes)
        self._check(out, switched=() if modes is None else tuple(modes))
        if self.observers.on_tick is not None:
            self.observers.on_tick(TickLog(state.time, state, self.wrenches.copy(),
                                           self.tcp_poses.copy(), targets or {}, out.qdot,
                                           dict(self.modes)))
        command = RobotCommand(out.qdot, _flags(self.grippers), _flags(self.scissors))
        self.state = self.sim.step(command)
        self.ticks += 1

    def _finite(self, readings: FloatArray) -> FloatArray:
        """The wrist readings (arms × 6) with a non-finite one replaced by that arm's last
        good reading; MAX_BAD_READINGS ticks in a row with one is a safe stop."""
        finite = np.isfinite(readings)
        if finite.all():
            self._bad_readings = 0
            self._good_readings = readings
            return readings
        bad = ~finite.all(axis=1)
        fixed = np.where(bad[:, None], self._good_readings, readings)
        self._good_readings = fixed
        self._bad_readings += 1
        if self._bad_readings >= MAX_BAD_READINGS and not self.machine.finished:
            arms = ", ".join(a for a, b in zip(self.arms, bad, strict=True) if b)
            self.steps.safe_stop(f"{self._bad_readings} non-finite readings in a row from the "
                                 f"{arms} wrist sensor")
        return fixed

    def _smooth_gaze(self) -> FloatArray | None:
        """The gaze point sent to the controller: :attr:`gaze` through a first-order filter
        (time constant GAZE_TIME_CONSTANT), so that a new point turns the head and torso
        without a step in their commands."""
        if self.gaze is None:
            self._gaze_command = None
        elif self._gaze_command is None:
            self._gaze_command = np.array(self.gaze, dtype=float)
        else:
            alpha = self.sim.dt / (GAZE_TIME_CONSTANT + self.sim.dt)
            self._gaze_command += alpha * (self.gaze - self._gaze_command)
        return self._gaze_command

    def _check(self, out: ControlOutput, switched: tuple[str, ...]) -> None:
        """Bookkeeping of one control output: safe stop after repeated rejections, joint
        limits, the TCP twist's jump at a mode switch (of the arms that switched)."""
        if out.status is ControlStatus.INPUT_REJECTED:
            self.rejected_ticks += 1
            if self.rejected_ticks >= MAX_REJECTED_TICKS and not self.machine.finished:
                self.steps.safe_stop(f"controller rejected {self.rejected_ticks} readings in "
                                     f"a row: {out.reason}")
            return
        self.rejected_ticks = 0
        self.tcp_poses = out.tcp_pose_array
        if switched:
            rows = [self.arms.index(a) for a in switched]
            jump = np.linalg.norm(out.tcp_twists[rows, :3] - self.last_twists[rows, :3], axis=1)
            self.max_switch_jump = max(self.max_switch_jump, float(np.max(jump)))
        self.last_twists = out.tcp_twists
        joints = self._joints
        joints[0], joints[1] = self.state.q, out.qdot
        lower, upper = self._bounds
        if not (lower <= joints).all() or not (joints <= upper).all():
            self.joint_limit_violations += 1

    def run(self, every: Callable[[], None] | None = None, period: int = 250) -> None:
        """Step until the machine finishes; at the time limit, a safe stop with its reason.
        ``every`` is called each ``period`` ticks (progress, a viewer)."""
        while not self.finished:
            self.step()
            if every is not None and self.ticks % period == 0:
                every()
        if not self.machine.finished:
            self.steps.safe_stop(f"time limit of {self.config.harvest.max_sim_time:.0f} s "
                                 "of simulated time reached")

    # ------------------------------------------------------------------ helpers for steps

    def tcp_pose(self, arm: str) -> Pose:
        """The arm's TCP pose at the current tick (world)."""
        p = self.tcp_poses[self.arms.index(arm)]
        return Pose(p[:3].copy(), p[3:12].reshape(3, 3).copy())

    def tcp_position(self, arm: str) -> FloatArray:
        """The arm's TCP position at the current tick (m, world; a view of this tick's poses)."""
        return self.tcp_poses[self.arms.index(arm), :3]

    def tcp_quaternion(self, arm: str) -> FloatArray:
        """The arm's TCP orientation (w, x, y, z)."""
        return matrix_to_quat(self.tcp_pose(arm).rotation)

    def reaches(self, arm: str, pose: Pose) -> bool:
        """Whether ``arm``'s TCP reaches ``pose`` within the joint limits: inverse kinematics
        on the robot model (base, torso and arm: what the controller may move), from the
        current joints and from the arm's working posture."""
        model = self.viewpoints.model
        site = model.site(f"{arm}_tcp").id
        body = model.body(model.site_bodyid[site]).name
        joints = (*BASE_JOINTS, *TORSO_JOINTS, *arm_joint_names(arm))
        for start in starts_for_ik(self.state.q, arm):
            _, position_error, orientation_error = reach.solve_pose(
                model, self._ik_data, start, body, model.site_pos[site], pose.position,
                pose.rotation, joints, orientation_weight=0.3)
            if position_error <= REACH_POSITION and orientation_error <= REACH_ORIENTATION:
                return True
        return False

    def _torso_frame(self, q: FloatArray) -> Pose:
        """The torso's pose (world) at joints ``q`` (21,): what carries the arms and the head."""
        data = self._ik_data
        data.qpos[self._qpos_addresses] = q
        mujoco.mj_kinematics(self.viewpoints.model, data)
        return Pose(data.xpos[self._torso_body].copy(),
                    data.xmat[self._torso_body].reshape(3, 3).copy())

    def observation_pose(self, arm: str) -> Pose:
        """``arm``'s observation TCP pose (world) for where the torso is now: the start's pose
        carried along with the torso, so that the arm stays out of the head camera's view
        however far the base has drifted or the torso turned."""
        start, now = self._start_torso, self._torso_frame(self.state.q)
        pose = self.observation_poses[self.arms.index(arm)]
        turn = now.rotation @ start.rotation.T
        return Pose(now.position + turn @ (pose.position - start.position),
                    turn @ pose.rotation)

    def wrench(self, arm: str) -> FloatArray:
        """The arm's processed wrench h (6,), world frame at the TCP."""
        return self.wrenches[self.arms.index(arm)]

    def close(self) -> None:
        """Free the world's rendering contexts."""
        self.sim.close()

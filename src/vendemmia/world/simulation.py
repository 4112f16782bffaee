"""The vineyard world: a MuJoCo simulation of the grape row, the robot and the operator.

≈ 440 lines: the facade of the world, its physics step and the world's rules below; a fifth
of it is the imports and re-exports of the names it has always offered (the jobs themselves
are in the modules listed further down).

``VineyardSim.reset(scenario, seed)`` builds the scene, ``step(command)`` advances it by one
control tick (dt = 2 ms, one physics step), ``render(camera)`` gives an RGB-D frame with its
intrinsics and pose. Nothing succeeds by fiat:

- the gripper holds a bunch only if, when its fingers have closed, the peduncle (or the top
  of the rachis, within 2 cm of the peduncle) lies between the jaws, crossing their plane
  roughly along the TCP's z, with no berry between the jaws (``world/tool_rules.py``, the
  tool's geometry from ``robot/farming_robot.py``); then the gripper is welded to that
  peduncle segment (or the bunch) with the current relative pose;
- the scissors free a bunch only if, when they have closed, the peduncle crosses the blades'
  cutting region with the blades' plane across it; then the peduncle's ``connect`` to the cane
  is removed and the bunch (with its peduncle) is free: held, it hangs from the gripper,
  otherwise it falls;
- a peduncle pulled beyond ``break_force`` (the force of its ``connect`` to the cane) tears:
  the bunch is free and damaged (event ``torn``), never counted as harvested;
- opening the gripper releases what it holds; a free bunch that comes to rest inside the crate
  is counted as harvested (event ``harvested``), one that comes to rest elsewhere (or a torn
  one anywhere) is ``dropped``: one of the two, once, when it has landed.

Contacts: the robot's links collide with the ground, posts, wires, canes, the crate and the
bunches' proxies (``robot/farming_robot.py``'s contact bits); canes are compliant (a soft
contact: a shoot gives way under an arm and pushes back); leaves never collide (an arm brushes
through foliage); the bunches' proxies collide with the robot, the ground, the posts and the
crate, with rolling and torsional friction so that a dropped bunch comes to rest.

The jobs are in their own modules: the settings in ``world/config.py``, the tools and the
bunches' fates in ``world/tools.py``, the cameras and segmentation in ``world/rendering.py``,
the ground truth in ``world/ground_truth.py``; ``VineyardSim`` steps the physics and joins them.

Determinism: all randomness (scene, sensor noise, depth noise, operator tremor) comes from
Generators seeded from (scenario, seed); the same calls give bit-identical states and images
on one machine.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.camera import RgbdFrame
from vendemmia.errors import ConfigurationError, InputError, SimulationError
from vendemmia.robot.farming_robot import ARMS, JOINT_NAMES, farming_robot_description
from vendemmia.validation import FloatArray, as_vector
from vendemmia.world import mjcf
from vendemmia.world.config import BREAK_FORCE, WorldConfig
from vendemmia.world.grip_point import cane_segments, clear_grip, grip_pose
from vendemmia.world.ground_truth import (
    GroundTruth,
    cut_point,
    extract_ground_truth,
    peduncle_points,
)
from vendemmia.world.operator import SimulatedOperator
from vendemmia.world.readout import Readout
from vendemmia.world.rendering import (
    CAMERAS,
    SEG_BACKGROUND,
    SEG_BUNCH,
    SEG_CANE,
    SEG_CLASS_NAMES,
    SEG_CONTAINER,
    SEG_GROUND,
    SEG_LEAF,
    SEG_PEDUNCLE,
    SEG_ROBOT,
    SEG_STRUCTURE,
    SceneViews,
    SegmentationFrame,
    peduncle_visibility,
)
from vendemmia.world.scenario import Scenario, SceneSpec, generate_scene, scenario_rng
from vendemmia.world.state import (
    ALL_OPEN,
    N_JOINTS,
    OPERATOR,
    Event,
    RobotCommand,
    WorldState,
    new_frozen,
)
from vendemmia.world.tools import (
    GRIPPER_CLOSED,
    OPERATOR_ACTING,
    SCISSORS_CLOSED,
    TOOL_CLOSE_TIMEOUT,
    BunchHandling,
)
from vendemmia.world.wrist_sensor import WristSensors

__all__ = [
    "BREAK_FORCE",
    "CAMERAS",
    "GRIPPER_CLOSED",
    "SCISSORS_CLOSED",
    "SEG_BACKGROUND",
    "SEG_BUNCH",
    "SEG_CANE",
    "SEG_CLASS_NAMES",
    "SEG_CONTAINER",
    "SEG_GROUND",
    "SEG_LEAF",
    "SEG_PEDUNCLE",
    "SEG_ROBOT",
    "SEG_STRUCTURE",
    "TOOL_CLOSE_TIMEOUT",
    "SegmentationFrame",
    "VineyardSim",
    "WorldConfig",
    "command",
    "peduncle_visibility",
]


class VineyardSim:
    """The simulated vineyard world (see module docstring)."""

    dt = 0.002

    def __init__(self, config: WorldConfig | None = None,
                 scenario: Scenario | str = "visible", seed: int = 0) -> None:
        self.config = config or WorldConfig()
        self._views: SceneViews | None = None
        self.reset(scenario, seed)

    # ------------------------------------------------------------------------------ setup

    def reset(self, scenario: Scenario | str, seed: int,
              q0: ArrayLike | None = None) -> WorldState:
        """Build the scene of ``scenario`` for ``seed``; the robot at its nominal posture
        (or at ``q0``, (21,)), everything at rest. Returns the initial state."""
        spec = generate_scene(scenario, seed)
        if not self.config.vineyard_look:
            spec = replace(spec, look=None)
        self._build(spec)
        if q0 is not None:
            self.set_joint_positions(q0)
        return self._state()

    def _build(self, spec: SceneSpec) -> None:
        if self._views is not None:
            self._views.close()
            self._views = None
        self.spec = spec
        self.model = mjcf.scene_model(spec)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetData(self.model, self.data)
        m = self.model
        master = scenario_rng(spec.scenario, spec.seed)
        seeds = master.integers(0, 2**63 - 1, 4)
        self._sensor_rng = np.random.default_rng(int(seeds[0]))
        depth_rng = np.random.default_rng(int(seeds[1]))
        operator_rng = np.random.default_rng(int(seeds[2]))
        self._joint_ids = np.array([m.joint(n).id for n in JOINT_NAMES], dtype=np.intp)
        self._qadr = m.jnt_qposadr[self._joint_ids].astype(np.intp)
        self._dadr = m.jnt_dofadr[self._joint_ids].astype(np.intp)
        self._act_ids = np.array([m.actuator(n).id for n in JOINT_NAMES], dtype=np.intp)
        self._torso_body = m.body("torso").id
        sensors = WristSensors(m, ARMS, self.config.wrist_sensor)

        # Robot at its nominal posture.
        posture = farming_robot_description().nominal_posture
        for name, value in posture.items():
            self.data.qpos[m.jnt_qposadr[m.joint(name).id]] = value
        mujoco.mj_forward(m, self.data)

        self._events: list[Event] = []
        self._events_tuple: tuple[Event, ...] = ()
        # The canes, which an operator asked again keeps out of the fingers; the bunches
        # asked about, and the grip (turn, depth) of each one asked about again.
        self._canes = cane_segments(spec.canes)
        self._asked: set[int] = set()
        self._grips: dict[int, tuple[float, float]] = {}
        self.operator = SimulatedOperator(
            m, self.config.operator, operator_rng, spec.operator_present,
            cut_pose_of=self._operator_goal,
        )
        self._tools = tools = BunchHandling(m, self.data, spec, self.config, self.operator,
                                            self._events)
        self._tcp, self._gripper_body = tools.tcp, tools.gripper_body
        self._wake = tools.wake  # the same set: the tools add to it, a step clears it
        self._ctrl = self.data.ctrl
        self._xfrc = self.data.xfrc_applied
        # The joint actuators' controls: consecutive in the generated model, one slice.
        first = int(self._act_ids[0])
        if not np.array_equal(self._act_ids, np.arange(first, first + N_JOINTS)):
            raise ConfigurationError("world: the joint actuators must be consecutive")
        self._ctrl_joints = self._ctrl[first:first + N_JOINTS]
        self._readout = Readout(
            m, self.data, self._qadr, self._dadr, sensors,
            np.array([[*tools.finger_q[a], tools.scissors_q[a], tools.scissors_q[a]]
                      for a in sensors.arms]).ravel(),
            np.tile([GRIPPER_CLOSED, SCISSORS_CLOSED], len(sensors.arms)),
        )
        self._readout.start(self._sensor_rng)
        self._layout = self._readout.block_layout
        self._arms = sensors.arms
        self._harvested_tuple: tuple[int, ...] = ()
        self._gripper_flags = self._scissors_flags = ALL_OPEN  # the last command's flags
        self._pushes: list[tuple[int, FloatArray, FloatArray | None]] = []
        self._xfrc_dirty = True
        self._operator_state = self.operator.status.state
        self._views = SceneViews(m, spec, self.config.shadows, self.config.depth_noise,
                                 depth_rng)

    def set_joint_positions(self, q: ArrayLike) -> None:
        """Place the robot at ``q`` (21,) at rest, before the episode starts (setting up tests
        and scenes).

        Raises:
            InputError: ``q`` not a finite (21,) vector or outside a joint's range; the
                episode already started (time > 0) or a bunch held (a teleport would drag
                it): use ``reset(..., q0=q)``.
        """
        qq = as_vector("q", q, N_JOINTS)
        if self.data.time > 0.0:
            raise InputError("q", f"the episode has started (t = {self.data.time:.3f} s): "
                             "place the robot through reset(..., q0=...)")
        holding = [arm for arm, held in self._tools.held.items() if held is not None]
        if holding:
            raise InputError("q", f"{holding[0]} holds a bunch: the robot cannot be placed")
        ranges = self.model.jnt_range[self._joint_ids]
        limited = self.model.jnt_limited[self._joint_ids].astype(bool)
        outside = limited & ((qq < ranges[:, 0]) | (qq > ranges[:, 1]))
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            raise InputError("q", f"{JOINT_NAMES[i]} = {qq[i]:.4g} outside its range "
                             f"[{ranges[i, 0]:.4g}, {ranges[i, 1]:.4g}]")
        self.data.qpos[self._qadr] = qq
        self.data.qvel[self._dadr] = 0.0
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------------------ stepping

    @property
    def time(self) -> float:
        """Simulation time (s)."""
        return float(self.data.time)

    def push(self, arm: str, force: ArrayLike, point: ArrayLike | None = None) -> None:
        """Apply a constant world-frame ``force`` (N) to ``arm``'s gripper at world ``point``
        (default: the TCP) on every step until :meth:`clear_pushes` (tests, disturbances)."""
        if arm not in ARMS:
            raise InputError("arm", f"expected one of {ARMS}, got {arm!r}")
        f = as_vector("force", force, 3)
        p = None if point is None else as_vector("point", point, 3)
        self._pushes.append((self._gripper_body[arm], f, p))

    def clear_pushes(self) -> None:
        """Remove every push."""
        self._pushes.clear()
        self._xfrc_dirty = True  # the last pushes' forces are still in xfrc_applied

    def request_help(self, arm: str, bunch: int) -> bool:
        """Ask the operator to help ``arm`` with bunch ``bunch`` (the index the caller's
        perception chose); False if the operator is absent or busy.

        The operator brings the tool to the grip a person chooses on that bunch's true
        peduncle (``world.grip_point``); asked about it again, having seen the fingers fail
        there, to the grip that keeps the canes farthest from the fingers
        (``grip_point.clear_grip``), for every later request too.

        Raises:
            InputError: an unknown arm; ``bunch`` not an int, out of range, negative, or a
                bunch no longer on the vine (cut, torn).
        """
        if arm not in ARMS:
            raise InputError("arm", f"expected one of {ARMS}, got {arm!r}")
        if isinstance(bunch, bool) or not isinstance(bunch, (int, np.integer)):
            raise InputError("bunch", f"expected a bunch index (int), got {bunch!r}")
        n = len(self.spec.bunches)
        if not 0 <= bunch < n:
            raise InputError("bunch", f"no bunch {bunch} (the scene has bunches 0..{n - 1})")
        bunch = int(bunch)
        if not self._tools.attached[bunch]:
            raise InputError("bunch", f"bunch {bunch} is no longer on the vine")
        ok = self.operator.request_help(arm, self.time, bunch)
        if ok and bunch in self._asked and bunch not in self._grips:  # its grip failed
            pts = peduncle_points(self.model, self.data, self.spec.bunches[bunch].name)
            self._grips[bunch] = clear_grip(pts, self.data.xpos[self._torso_body],
                                            self.config.operator.grip_drop, self._canes)
        if ok:
            self._asked.add(bunch)
        self._events.append(Event(self.time, OPERATOR,
                                  f"help requested for {arm}: {'coming' if ok else 'no answer'}",
                                  arm=arm, bunch=bunch))
        return ok

    def bunch_near(self, point: ArrayLike) -> int | None:
        """The attached bunch whose cut point is nearest ``point`` (world, m): the bunch a
        person understands the robot means when it points there; None if none is attached."""
        p = as_vector("point", point, 3)
        attached = [i for i, on in enumerate(self._tools.attached) if on]
        if not attached:
            return None
        return min(attached, key=lambda i: float(np.linalg.norm(self._cut_point(i) - p)))

    def step(self, command: RobotCommand) -> WorldState:
        """Apply ``command`` for one tick (one physics step of 2 ms) and return the state."""
        if not isinstance(command, RobotCommand):
            raise InputError("command", f"expected a RobotCommand, got {type(command).__name__}")
        m, d = self.model, self.data
        self._ctrl_joints[:] = command.joint_velocities
        gripper, scissors = command.gripper_closed, command.scissors_closed
        if gripper is not self._gripper_flags or scissors is not self._scissors_flags:
            # (commands most often share the flags of the last one: ALL_OPEN)
            tools = self._tools
            if gripper != tools.gripper_cmd or scissors != tools.scissors_cmd:
                tools.apply_command(command)
            self._gripper_flags, self._scissors_flags = gripper, scissors

        if (self._xfrc_dirty or self._pushes or self._wake
                or self.operator.status.state in OPERATOR_ACTING):
            self._apply_forces()
        mujoco.mj_step(m, d)
        block, diverged = self._readout.read(self._sensor_rng)
        if diverged:
            raise SimulationError(f"physics diverged at t = {d.time:.4f} s (NaN, Inf or a huge"
                                  " value in the state)")
        self._after_step()
        return self._state(block)

    def _apply_forces(self) -> None:
        """The external forces of the coming step in ``xfrc_applied``: the pushes, a wake-up
        touch, the operator's hand; cleared once nothing applies them any more."""
        d = self.data
        xfrc = self._xfrc
        if self._xfrc_dirty or self._pushes:
            xfrc[:] = 0.0
            self._xfrc_dirty = False
        if self._wake:
            for body in self._wake:  # a negligible force wakes a sleeping bunch
                xfrc[body, 2] = 1e-9
            self._xfrc_dirty = True
            self._wake.clear()
        for body, force, point in self._pushes:
            p = d.site_xpos[self._tcp[self._arm_of_body(body)]] if point is None else point
            xfrc[body, :3] += force
            xfrc[body, 3:] += np.cross(p - d.xipos[body], force)
        if self.operator.apply(d):
            self._xfrc_dirty = True

    def _arm_of_body(self, body: int) -> str:
        for arm, b in self._gripper_body.items():
            if b == body:
                return arm
        raise InputError("arm", "not a gripper body")

    def _after_step(self) -> None:
        tools = self._tools
        if tools.closing:  # a grasp or a cut waits for its tool to close
            tools.finish_closing()
        state = self.operator.status.state
        if state != self._operator_state:
            self._events.append(Event(self.time, OPERATOR, f"operator {state}",
                                      arm=self.operator.status.arm,
                                      bunch=self.operator.status.bunch))
            self._operator_state = state
        if tools.pulling():
            tools.check_stems()
        tools.check_free_bunches()

    # ------------------------------------------------------------------------------ state

    def _state(self, block: FloatArray | None = None) -> WorldState:
        # Hot path (every step): the arrays of the state are made from the fresh block of the
        # readout when they are first used.
        if block is None:
            block, _ = self._readout.read(self._sensor_rng)
        if len(self._events) != len(self._events_tuple):
            self._events_tuple = tuple(self._events)
        harvested = self._tools.harvested
        if len(harvested) != len(self._harvested_tuple):
            self._harvested_tuple = tuple(sorted(harvested))
        return new_frozen(
            WorldState,
            time=self.data.time,
            held=self._tools.held_view,
            harvested=self._harvested_tuple,
            events=self._events_tuple,
            readout=block,
            layout=self._layout,
            arms=self._arms,
        )

    @property
    def events(self) -> tuple[Event, ...]:
        """Every event so far."""
        return tuple(self._events)

    def state(self) -> WorldState:
        """The current state (a fresh sensor sample)."""
        return self._state()

    # ------------------------------------------------------------------------------ truth

    def _cut_point(self, index: int) -> FloatArray:
        return cut_point(peduncle_points(self.model, self.data, self.spec.bunches[index].name))

    def _operator_goal(self, index: int) -> tuple[FloatArray, FloatArray]:
        """Where the operator brings the TCP for bunch ``index``: the grip a person chooses on
        its peduncle (``world.grip_point``), approached horizontally from the robot's torso."""
        pts = peduncle_points(self.model, self.data, self.spec.bunches[index].name)
        torso, drop = self.data.xpos[self._torso_body], self.config.operator.grip_drop
        turn, depth = self._grips.get(index, (0.0, None))
        return grip_pose(pts, torso, drop, turn, depth)

    def ground_truth(self) -> GroundTruth:
        """The true state of every bunch (for evaluation only)."""
        tools = self._tools
        return extract_ground_truth(self.spec, self.model, self.data, tools.attached,
                                    tools.held, tools.harvested, tools.torn)

    # ------------------------------------------------------------------------------ cameras

    def render(self, camera: str, width: int = 640, height: int = 480,
               noise: bool = True) -> RgbdFrame:
        """An RGB-D frame of ``camera`` (``CAMERAS``) with intrinsics and world pose.

        ``noise=True`` applies the D435-like depth model (seeded); ``noise=False`` gives the
        clean metric z-depth (0 only where nothing is seen).
        """
        return self._views.render(self.data, camera, width, height, noise)

    def render_segmentation(self, camera: str, width: int = 640, height: int = 480,
                            only: str | None = None) -> SegmentationFrame:
        """Ground-truth segmentation of ``camera`` (evaluation only).

        ``only="peduncle"`` draws the peduncles alone (nothing occludes them): comparing its
        pixel count with the full render measures occlusion.
        """
        return self._views.render_segmentation(self.data, camera, width, height, only)

    def close(self) -> None:
        """Free the rendering contexts."""
        if self._views is not None:
            self._views.close()

    def __enter__(self) -> VineyardSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def command(velocities: ArrayLike | None = None, *, grippers: Mapping[str, bool] | None = None,
            scissors: Mapping[str, bool] | None = None) -> RobotCommand:
    """Shorthand for a RobotCommand."""
    v = np.zeros(N_JOINTS) if velocities is None else as_vector("joint_velocities",
                                                                velocities, N_JOINTS)
    return RobotCommand(v, dict(grippers or {}), dict(scissors or {}))

"""The vineyard world: a MuJoCo simulation of the grape row, the robot and the operator.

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

Determinism: all randomness (scene, sensor noise, depth noise, operator tremor) comes from
Generators seeded from (scenario, seed); the same calls give bit-identical states and images
on one machine.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from vendemmia.camera import RgbdFrame
from vendemmia.errors import ConfigurationError, InputError, SimulationError
from vendemmia.robot.farming_robot import (
    ARMS,
    FINGER_TRAVEL,
    JOINT_NAMES,
    SCISSORS_TRAVEL,
    TOOL_ANGLE,
    TOOL_ANGLE_MAX,
    TOOL_MARGIN,
    TOOL_MARGIN_MAX,
    farming_robot_description,
)
from vendemmia.validation import FloatArray, as_vector
from vendemmia.world import mjcf
from vendemmia.world.cameras import CameraRenderer
from vendemmia.world.depth_noise import DepthNoiseModel
from vendemmia.world.grip_point import grip_pose
from vendemmia.world.ground_truth import GroundTruth, extract_ground_truth, peduncle_points
from vendemmia.world.operator import APPROACHING, GUIDING, OperatorConfig, SimulatedOperator
from vendemmia.world.readout import Readout
from vendemmia.world.scenario import (
    CUT_BELOW_CANE,
    Scenario,
    SceneSpec,
    generate_scene,
    scenario_rng,
)
from vendemmia.world.state import (
    ALL_OPEN,
    CUT_FAILED,
    CUT_OK,
    DROPPED,
    GRASP_FAILED,
    GRASP_OK,
    HARVESTED,
    N_JOINTS,
    OPERATOR,
    RELEASED,
    TORN,
    Event,
    RobotCommand,
    WorldState,
    new_frozen,
)
from vendemmia.world.tool_rules import RACHIS, Verdict, cut_verdict, grasp_verdict
from vendemmia.world.wrist_sensor import WristSensorConfig, WristSensors

CAMERAS = ("head_camera", "left_wrist_camera", "right_wrist_camera")
_OPERATOR_ACTING = (APPROACHING, GUIDING)  # the operator's states that may push the tool
GRIPPER_CLOSED = FINGER_TRAVEL
SCISSORS_CLOSED = SCISSORS_TRAVEL
# Segmentation classes.
SEG_BACKGROUND = 0
SEG_BUNCH = 1
SEG_PEDUNCLE = 2
SEG_LEAF = 3
SEG_CANE = 4
SEG_STRUCTURE = 5
SEG_ROBOT = 6
SEG_CONTAINER = 7
SEG_GROUND = 8
SEG_CLASS_NAMES = ("background", "bunch", "peduncle", "leaf", "cane", "structure", "robot",
                   "container", "ground")
# The force that tears a grape peduncle from its cane (N). No measured tensile strength of
# table-grape peduncles was at hand: 80 N is an assumption, ≈ 1.5–2.5 MPa over the
# peduncles' 32–55 mm² cross-section (radius 3.2–4.2 mm), an order of magnitude above the
# weight of the heaviest bunch (≈ 6 N) and well below what the arm can pull (it pulled 395 N
# on an uncut stem); set ``WorldConfig.break_force`` from a measurement of the variety.
BREAK_FORCE = 80.0
_STEM_LABELS = ("ped0", "ped1", "ped2", RACHIS)
TOOL_CLOSE_TIMEOUT = 0.5  # s: a tool not closed by then is blocked (free, they close in 0.2 s)
_TOOL_REACH = 0.35  # m: bunches farther than this from a tool are not tested by its rules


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


@dataclass(frozen=True)
class SegmentationFrame:
    """Ground-truth segmentation of a camera view (evaluation only).

    Attributes:
        geom: (H, W) int32 MuJoCo geom id per pixel, −1 = background.
        category: (H, W) uint8 class per pixel (``SEG_CLASS_NAMES``).
        instance: (H, W) int32 bunch index for bunch and peduncle pixels, −1 elsewhere.
        name: camera name.
    """

    geom: NDArray[np.int32]
    category: NDArray[np.uint8]
    instance: NDArray[np.int32]
    name: str

    def mask(self, category: int, instance: int | None = None) -> NDArray[np.bool_]:
        """Pixels of a class (and bunch index, if given)."""
        m = self.category == category
        if instance is not None:
            m &= self.instance == instance
        return m


class VineyardSim:
    """The simulated vineyard world (see module docstring)."""

    dt = 0.002

    def __init__(self, config: WorldConfig | None = None,
                 scenario: Scenario | str = "visible", seed: int = 0) -> None:
        self.config = config or WorldConfig()
        self._renderer: CameraRenderer | None = None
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
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.spec = spec
        self.model = mjcf.scene_model(spec)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetData(self.model, self.data)
        m = self.model
        master = scenario_rng(spec.scenario, spec.seed)
        seeds = master.integers(0, 2**63 - 1, 4)
        self._sensor_rng = np.random.default_rng(int(seeds[0]))
        self._depth_rng = np.random.default_rng(int(seeds[1]))
        self._operator_rng = np.random.default_rng(int(seeds[2]))
        self._joint_ids = np.array([m.joint(n).id for n in JOINT_NAMES], dtype=np.intp)
        self._qadr = m.jnt_qposadr[self._joint_ids].astype(np.intp)
        self._dadr = m.jnt_dofadr[self._joint_ids].astype(np.intp)
        self._act_ids = np.array([m.actuator(n).id for n in JOINT_NAMES], dtype=np.intp)
        # Both fingers' servos, commanded alike.
        self._gripper_act = {a: [m.actuator(f"{a}_gripper").id, m.actuator(f"{a}_gripper_b").id]
                             for a in ARMS}
        self._scissors_act = {a: m.actuator(f"{a}_scissors").id for a in ARMS}
        self._finger_q = {a: [m.jnt_qposadr[m.joint(f"{a}_finger_{f}").id] for f in "ab"]
                          for a in ARMS}
        self._scissors_q = {a: m.jnt_qposadr[m.joint(f"{a}_scissors").id] for a in ARMS}
        self._tcp = {a: m.site(f"{a}_tcp").id for a in ARMS}
        self._blade = {a: m.site(f"{a}_blade").id for a in ARMS}
        self._gripper_body = {a: m.body(f"{a}_gripper").id for a in ARMS}
        self._torso_body = m.body("torso").id
        self._stem_eq = [m.equality(f"{b.name}_stem").id for b in spec.bunches]
        self._bunch_body = [m.body(b.name).id for b in spec.bunches]
        sensors = WristSensors(m, ARMS, self.config.wrist_sensor)

        # Robot at its nominal posture.
        posture = farming_robot_description().nominal_posture
        for name, value in posture.items():
            self.data.qpos[m.jnt_qposadr[m.joint(name).id]] = value
        mujoco.mj_forward(m, self.data)

        self._attached = [True] * len(spec.bunches)
        self._held: dict[str, int | None] = {a: None for a in ARMS}
        self._held_view: Mapping[str, int | None] = MappingProxyType(dict(self._held))
        self._held_eq: dict[str, int | None] = {a: None for a in ARMS}
        self._harvested: set[int] = set()
        self._dropped: set[int] = set()
        self._torn: set[int] = set()
        # Per equality: the bunch whose stem it is (−1: a grasp weld), for the stems' pull.
        self._stem_of_eq = np.full(m.neq, -1, dtype=np.intp)
        self._stem_of_eq[self._stem_eq] = np.arange(len(self._stem_eq))
        self._rest_since: dict[int, float] = {}
        self._events: list[Event] = []
        self._events_tuple: tuple[Event, ...] = ()
        self._ctrl = self.data.ctrl
        self._xfrc = self.data.xfrc_applied
        # The joint actuators' controls: consecutive in the generated model, one slice.
        first = int(self._act_ids[0])
        if not np.array_equal(self._act_ids, np.arange(first, first + N_JOINTS)):
            raise ConfigurationError("world: the joint actuators must be consecutive")
        self._ctrl_joints = self._ctrl[first:first + N_JOINTS]
        self._readout = Readout(
            m, self.data, self._qadr, self._dadr, sensors,
            np.array([[*self._finger_q[a], self._scissors_q[a], self._scissors_q[a]]
                      for a in sensors.arms]).ravel(),
            np.tile([GRIPPER_CLOSED, SCISSORS_CLOSED], len(sensors.arms)),
        )
        self._readout.start(self._sensor_rng)
        self._layout = self._readout.block_layout
        self._arms = sensors.arms
        self._harvested_tuple: tuple[int, ...] = ()
        self._gripper_cmd = {a: False for a in ARMS}
        self._gripper_flags = self._scissors_flags = ALL_OPEN  # the last command's flags
        self._scissors_cmd = {a: False for a in ARMS}
        self._grasp_pending = {a: False for a in ARMS}
        self._cut_pending = {a: False for a in ARMS}
        self._tool_closing = False  # some grasp or cut pending
        self._closing_since: dict[tuple[str, str], float] = {}  # s, (arm, tool) → start
        self._pushes: list[tuple[int, FloatArray, FloatArray | None]] = []
        self._wake: set[int] = set()
        self._xfrc_dirty = True
        self.operator = SimulatedOperator(
            m, self.config.operator, self._operator_rng, spec.operator_present,
            cut_pose_of=self._operator_goal,
        )
        self._operator_state = self.operator.status.state
        self._geom_class, self._geom_bunch = self._classify_geoms()

    def _classify_geoms(self) -> tuple[NDArray[np.uint8], NDArray[np.int32]]:
        m = self.model
        cls = np.zeros(m.ngeom + 1, dtype=np.uint8)  # last entry: background (−1)
        inst = np.full(m.ngeom + 1, -1, dtype=np.int32)
        for g in range(m.ngeom):
            name = m.geom(g).name
            group = int(m.geom_group[g])
            if name.startswith("bunch"):
                idx = int(name[5:].split("_", 1)[0])
                inst[g] = idx
                cls[g] = SEG_PEDUNCLE if "_ped" in name else SEG_BUNCH
            elif name.startswith("leaf"):
                cls[g] = SEG_LEAF
            elif name.startswith(("cane", "wire")):
                cls[g] = SEG_CANE
            elif name.startswith("post"):
                cls[g] = SEG_STRUCTURE
            elif name.startswith(("crate", "stand")):
                cls[g] = SEG_CONTAINER
            elif name == "ground":
                cls[g] = SEG_GROUND
            elif group == mjcf.GROUP_ROBOT:
                cls[g] = SEG_ROBOT
            else:
                cls[g] = SEG_STRUCTURE
        return cls, inst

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
        holding = [arm for arm, held in self._held.items() if held is not None]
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
        peduncle (``world.grip_point``).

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
        if not self._attached[bunch]:
            raise InputError("bunch", f"bunch {bunch} is no longer on the vine")
        ok = self.operator.request_help(arm, self.time, bunch)
        self._events.append(Event(self.time, OPERATOR,
                                  f"help requested for {arm}: {'coming' if ok else 'no answer'}",
                                  arm=arm, bunch=bunch))
        return ok

    def bunch_near(self, point: ArrayLike) -> int | None:
        """The attached bunch whose cut point is nearest ``point`` (world, m): the bunch a
        person understands the robot means when it points there; None if none is attached."""
        p = as_vector("point", point, 3)
        attached = [i for i, on in enumerate(self._attached) if on]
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
            if gripper != self._gripper_cmd or scissors != self._scissors_cmd:
                self._apply_tool_command(command)
            self._gripper_flags, self._scissors_flags = gripper, scissors

        if (self._xfrc_dirty or self._pushes or self._wake
                or self.operator.status.state in _OPERATOR_ACTING):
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

    def _apply_tool_command(self, command: RobotCommand) -> None:
        """Gripper and scissors flags changed: edges start grasps/cuts, opening releases."""
        ctrl = self._ctrl
        for arm in ARMS:
            close_g = command.gripper_closed[arm]
            if close_g and not self._gripper_cmd[arm]:
                self._grasp_pending[arm] = True
                self._closing_since[arm, "fingers"] = float(self.data.time)
            if not close_g and self._gripper_cmd[arm]:
                self._grasp_pending[arm] = False
                self._release(arm)
            self._gripper_cmd[arm] = close_g
            ctrl[self._gripper_act[arm]] = GRIPPER_CLOSED if close_g else 0.0  # (both)
            close_s = command.scissors_closed[arm]
            if close_s and not self._scissors_cmd[arm]:
                self._cut_pending[arm] = True
                self._closing_since[arm, "scissors"] = float(self.data.time)
            if not close_s:
                self._cut_pending[arm] = False
            self._scissors_cmd[arm] = close_s
            ctrl[self._scissors_act[arm]] = SCISSORS_CLOSED if close_s else 0.0
        self._tool_closing = self._any_tool_pending()

    def _closed(self, arm: str, tool: str) -> bool:
        """Whether ``arm``'s closing ``tool`` ("fingers" or "scissors") has closed (then its
        rule decides); one that could not close in ``TOOL_CLOSE_TIMEOUT`` is blocked by
        something too big or too hard between its jaws: the attempt fails, saying so."""
        if tool == "fingers":  # the least-closed finger: one held off holds the jaws open
            travel = float(self.data.qpos[self._finger_q[arm]].min()) / GRIPPER_CLOSED
            kind = GRASP_FAILED
        else:
            travel, kind = self.data.qpos[self._scissors_q[arm]] / SCISSORS_CLOSED, CUT_FAILED
        if travel >= 0.9:
            return True
        if self.data.time - self._closing_since[arm, tool] > TOOL_CLOSE_TIMEOUT:
            self._events.append(Event(self.time, kind, f"{arm} {tool} blocked at "
                                      f"{travel:.0%} of their travel after "
                                      f"{TOOL_CLOSE_TIMEOUT:.1f} s (something between them "
                                      "stops them)", arm=arm))
            if tool == "fingers":
                self._grasp_pending[arm] = False
            else:
                self._cut_pending[arm] = False
        return False

    def _any_tool_pending(self) -> bool:
        return any(self._grasp_pending.values()) or any(self._cut_pending.values())

    def _arm_of_body(self, body: int) -> str:
        for arm, b in self._gripper_body.items():
            if b == body:
                return arm
        raise InputError("arm", "not a gripper body")

    def _after_step(self) -> None:
        if self._tool_closing:  # a grasp or a cut waits for its tool to close
            for arm in ARMS:
                if self._grasp_pending[arm] and self._closed(arm, "fingers"):
                    self._grasp_pending[arm] = False
                    self._try_grasp(arm)
                if self._cut_pending[arm] and self._closed(arm, "scissors"):
                    self._cut_pending[arm] = False
                    self._try_cut(arm)
            self._tool_closing = self._any_tool_pending()
        state = self.operator.status.state
        if state != self._operator_state:
            self._events.append(Event(self.time, OPERATOR, f"operator {state}",
                                      arm=self.operator.status.arm,
                                      bunch=self.operator.status.bunch))
            self._operator_state = state
        if self._pulling():
            self._check_stems()
        self._check_free_bunches()

    def _pulling(self) -> bool:
        """Whether something may pull on a peduncle: a held bunch still on the vine, or a
        contact somewhere (an arm pushing a bunch)."""
        if self.data.ncon > 0:
            return True
        return any(h is not None and self._attached[h] for h in self._held.values())

    # ------------------------------------------------------------------------------ grasp/cut

    def _stem_in_tcp(self, arm: str, index: int
                     ) -> tuple[FloatArray, tuple[str, ...], FloatArray]:
        """Bunch ``index``'s stem in ``arm``'s TCP frame: the polyline from the cane down the
        peduncle and the rachis (k, 3), each segment's label, and the peduncle–rachis
        junction."""
        d = self.data
        b = self.spec.bunches[index]
        body = self._bunch_body[index]
        top = d.xpos[body]
        down = -d.xmat[body].reshape(3, 3)[:, 2]
        world = np.vstack([peduncle_points(self.model, d, b.name),
                           top + mjcf.RACHIS_LENGTH_FRACTION * b.rachis_length * down])
        site = self._tcp[arm]
        origin, rot = d.site_xpos[site], d.site_xmat[site].reshape(3, 3)
        local = (world - origin) @ rot
        return local, _STEM_LABELS, local[-2]

    def _berries_in_tcp(self, arm: str, index: int) -> tuple[FloatArray, FloatArray]:
        d = self.data
        b = self.spec.bunches[index]
        body = self._bunch_body[index]
        world = d.xpos[body] + b.berry_positions @ d.xmat[body].reshape(3, 3).T
        site = self._tcp[arm]
        return (world - d.site_xpos[site]) @ d.site_xmat[site].reshape(3, 3), b.berry_radii

    def _near_tool(self, arm: str, candidates: list[int]) -> list[int]:
        tcp = self.data.site_xpos[self._tcp[arm]]
        return [i for i in candidates
                if np.linalg.norm(self.data.xpos[self._bunch_body[i]] - tcp)
                <= _TOOL_REACH + self.spec.bunches[i].peduncle_length]

    def _set_held(self, arm: str, bunch: int | None) -> None:
        self._held[arm] = bunch
        self._held_view = MappingProxyType(dict(self._held))  # the states' read-only copy

    @staticmethod
    def _best(verdicts: list[tuple[int, Verdict]]) -> tuple[int, Verdict] | None:
        for item in verdicts:
            if item[1].ok:
                return item
        return min(verdicts, key=lambda item: item[1].badness) if verdicts else None

    def _try_grasp(self, arm: str) -> None:
        if self._held[arm] is not None:
            return
        cfg = self.config
        held = set(self._held.values())
        candidates = self._near_tool(arm, [i for i in range(len(self.spec.bunches))
                                           if i not in held and i not in self._harvested])
        verdicts = []
        for i in candidates:
            points, labels, junction = self._stem_in_tcp(arm, i)
            berries, radii = self._berries_in_tcp(arm, i)
            verdicts.append((i, grasp_verdict(points, labels, junction, berries, radii,
                                              cfg.grasp_tolerance, cfg.grasp_angle_tolerance)))
        best = self._best(verdicts)
        if best is None:
            self._events.append(Event(self.time, GRASP_FAILED,
                                      f"{arm} closed on nothing (no bunch within reach)",
                                      arm=arm))
            return
        index, verdict = best
        name = self.spec.bunches[index].name
        if not verdict.ok:
            self._events.append(Event(self.time, GRASP_FAILED,
                                      f"{arm} closed on nothing: {name}'s stem "
                                      f"{verdict.reason}", arm=arm, bunch=index))
            return
        what = verdict.segment
        eq_name = f"{arm}_grasp_{name}" if what == RACHIS else f"{arm}_grasp_{name}_{what}"
        body2 = (self._bunch_body[index] if what == RACHIS
                 else self.model.body(f"{name}_{what}").id)
        eq = self.model.equality(eq_name).id
        self._activate_weld(eq, self._gripper_body[arm], body2)
        self._set_held(arm, index)
        self._held_eq[arm] = eq
        self._wake.add(self._bunch_body[index])
        self._rest_since.pop(index, None)
        self._events.append(Event(self.time, GRASP_OK, f"{arm} holds {name} by {what}",
                                  arm=arm, bunch=index))

    def _activate_weld(self, eq: int, body1: int, body2: int) -> None:
        """Activate weld ``eq`` holding body2 where it is now relative to body1."""
        d = self.data
        p1, r1 = d.xpos[body1], d.xmat[body1].reshape(3, 3)
        p2, r2 = d.xpos[body2], d.xmat[body2].reshape(3, 3)
        # eq_data: anchor (3, in body2's frame), relpose: body1 in body2's frame? MuJoCo's weld
        # uses (pos, quat) of body2 relative to body1 ... measured: the frame of body1 as
        # seen from body2 makes the constraint violation zero (checked in the tests).
        rel_pos = r1.T @ (p2 - p1)
        rel_rot = r1.T @ r2
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rel_rot.ravel())
        self.model.eq_data[eq, 0:3] = 0.0
        self.model.eq_data[eq, 3:6] = rel_pos
        self.model.eq_data[eq, 6:10] = quat
        self.model.eq_data[eq, 10] = 1.0
        d.eq_active[eq] = 1

    def _release(self, arm: str) -> None:
        index = self._held[arm]
        if index is None:
            return
        eq = self._held_eq[arm]
        if eq is not None:
            self.data.eq_active[eq] = 0
        self._set_held(arm, None)
        self._held_eq[arm] = None
        self._wake.add(self._bunch_body[index])
        self._events.append(Event(self.time, RELEASED,
                                  f"{arm} released {self.spec.bunches[index].name}",
                                  arm=arm, bunch=index))

    def _try_cut(self, arm: str) -> None:
        cfg = self.config
        candidates = self._near_tool(arm, [i for i, on in enumerate(self._attached) if on])
        verdicts = []
        for i in candidates:
            points, labels, _ = self._stem_in_tcp(arm, i)
            verdicts.append((i, cut_verdict(points, labels, cfg.cut_tolerance,
                                            cfg.cut_angle_tolerance)))
        best = self._best(verdicts)
        if best is None:
            self._events.append(Event(self.time, CUT_FAILED,
                                      f"{arm} cut air (no peduncle within reach)", arm=arm))
            return
        index, verdict = best
        name = self.spec.bunches[index].name
        if not verdict.ok:
            self._events.append(Event(self.time, CUT_FAILED, f"{arm} cut air: {name}'s "
                                      f"peduncle {verdict.reason}", arm=arm, bunch=index))
            return
        self._free(index)
        self._events.append(Event(self.time, CUT_OK,
                                  f"{arm} cut {name} ({verdict.segment})", arm=arm,
                                  bunch=index))

    def _free(self, index: int) -> None:
        """Bunch ``index`` leaves the vine (cut or torn); an operator guiding the tool to it
        lets go (there is no stem left to guide to)."""
        self.data.eq_active[self._stem_eq[index]] = 0
        self._attached[index] = False
        self._wake.add(self._bunch_body[index])
        self._rest_since.pop(index, None)
        operator = self.operator.status
        if operator.bunch == index and operator.state in _OPERATOR_ACTING:
            self.operator.cancel()
            self._events.append(Event(self.time, OPERATOR, f"operator lets go: "
                                      f"{self.spec.bunches[index].name} left the vine",
                                      arm=operator.arm, bunch=index))

    def _check_stems(self) -> None:
        """Tear every peduncle pulled beyond ``break_force``: the pull is the force of its
        ``connect`` to the cane (the constraint's three rows, world frame)."""
        d = self.data
        ne = int(d.ne)
        if ne == 0:
            return
        stems = self._stem_of_eq[d.efc_id[:ne]]
        rows = stems >= 0
        if not rows.any():
            return
        force = d.efc_force[:ne][rows]
        pull = np.sqrt(np.bincount(stems[rows], weights=force * force,
                                   minlength=len(self._stem_eq)))
        for index in np.flatnonzero(pull > self.config.break_force):
            index = int(index)
            if not self._attached[index]:
                continue
            self._free(index)
            self._torn.add(index)
            self._events.append(Event(
                self.time, TORN, f"{self.spec.bunches[index].name}'s peduncle tore: pulled "
                f"with {pull[index]:.0f} N (it breaks at {self.config.break_force:.0f} N); "
                "the bunch is damaged", bunch=index))

    def _check_free_bunches(self) -> None:
        if all(self._attached):  # nothing has been cut: nothing can fall (most steps)
            return
        d = self.data
        held = set(v for v in self._held.values() if v is not None)
        for i, attached in enumerate(self._attached):
            if attached or i in held or i in self._harvested or i in self._dropped:
                continue
            body = self._bunch_body[i]
            adr = self.model.body_dofadr[body]  # the free joint: linear velocity first
            speed = float(np.linalg.norm(d.qvel[adr:adr + 3]))
            if speed > self.config.settle_speed:
                self._rest_since.pop(i, None)
                continue
            since = self._rest_since.setdefault(i, self.time)
            if self.time - since < self.config.settle_time:
                continue
            center = d.xipos[body]  # the berries' centre of mass (the body's origin is the
            name = self.spec.bunches[i].name  # rachis top, above the rim in a deep crate)
            if i not in self._torn and self.spec.container.contains(center):
                self._harvested.add(i)
                self._events.append(Event(self.time, HARVESTED, f"{name} is in the crate",
                                          bunch=i))
            else:
                self._dropped.add(i)
                where = "in the crate" if self.spec.container.contains(center) else \
                    "outside the crate"
                torn = " torn (damaged, not harvested)" if i in self._torn else ""
                self._events.append(Event(self.time, DROPPED,
                                          f"{name}{torn} came to rest {where} at "
                                          f"{np.round(center, 2).tolist()}", bunch=i))

    # ------------------------------------------------------------------------------ state

    def _state(self, block: FloatArray | None = None) -> WorldState:
        # Hot path (every step): the arrays of the state are made from the fresh block of the
        # readout when they are first used.
        if block is None:
            block, _ = self._readout.read(self._sensor_rng)
        if len(self._events) != len(self._events_tuple):
            self._events_tuple = tuple(self._events)
        if len(self._harvested) != len(self._harvested_tuple):
            self._harvested_tuple = tuple(sorted(self._harvested))
        return new_frozen(
            WorldState,
            time=self.data.time,
            held=self._held_view,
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
        pts = peduncle_points(self.model, self.data, self.spec.bunches[index].name)
        direction = pts[1] - pts[0]
        direction /= max(float(np.linalg.norm(direction)), 1e-12)
        return pts[0] + CUT_BELOW_CANE * direction

    def _operator_goal(self, index: int) -> tuple[FloatArray, FloatArray]:
        """Where the operator brings the TCP for bunch ``index``: the grip a person chooses on
        its peduncle (``world.grip_point``), approached horizontally from the robot's torso."""
        pts = peduncle_points(self.model, self.data, self.spec.bunches[index].name)
        return grip_pose(pts, self.data.xpos[self._torso_body], self.config.operator.grip_drop)

    def ground_truth(self) -> GroundTruth:
        """The true state of every bunch (for evaluation only)."""
        return extract_ground_truth(self.spec, self.model, self.data, self._attached,
                                    self._held, self._harvested, self._torn)

    # ------------------------------------------------------------------------------ cameras

    def _get_renderer(self) -> CameraRenderer:
        if self._renderer is None:
            self._renderer = CameraRenderer(
                self.model, **mjcf.camera_settings(self.spec, self.config.shadows))
        return self._renderer

    @staticmethod
    def _check_size(width: int, height: int) -> tuple[int, int]:
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise InputError(name, f"must be a positive integer, got {value!r}")
        if width > 640 or height > 480:
            raise InputError("width", f"at most 640x480, got {width}x{height}")
        return int(width), int(height)

    def render(self, camera: str, width: int = 640, height: int = 480,
               noise: bool = True) -> RgbdFrame:
        """An RGB-D frame of ``camera`` (``CAMERAS``) with intrinsics and world pose.

        ``noise=True`` applies the D435-like depth model (seeded); ``noise=False`` gives the
        clean metric z-depth (0 only where nothing is seen).
        """
        width, height = self._check_size(width, height)
        renderer = self._get_renderer()
        cam = renderer.camera_id(camera)
        rgb, depth = renderer.render_rgbd(self.data, camera, width, height)
        if noise:
            depth = self.config.depth_noise.apply_rendered(
                depth, rgb, self._depth_rng, renderer.intrinsics(camera, width, height).fx)
        return RgbdFrame(
            rgb=rgb,
            depth=depth,
            intrinsics=renderer.intrinsics(camera, width, height),
            camera_to_world=renderer.camera_to_world(self.data, cam),
            name=camera,
            time=self.time,
        )

    def render_segmentation(self, camera: str, width: int = 640, height: int = 480,
                            only: str | None = None) -> SegmentationFrame:
        """Ground-truth segmentation of ``camera`` (evaluation only).

        ``only="peduncle"`` draws the peduncles alone (nothing occludes them): comparing its
        pixel count with the full render measures occlusion.
        """
        width, height = self._check_size(width, height)
        groups = None
        if only is not None:
            if only != "peduncle":
                raise InputError("only", f"expected None or 'peduncle', got {only!r}")
            groups = (mjcf.GROUP_PEDUNCLE,)
        geom = self._get_renderer().render_segmentation(self.data, camera, width, height,
                                                        groups)
        return SegmentationFrame(geom=geom, category=self._geom_class[geom],
                                 instance=self._geom_bunch[geom], name=camera)

    def close(self) -> None:
        """Free the rendering contexts."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> VineyardSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def peduncle_visibility(sim: VineyardSim, camera: str, bunch: int, width: int = 320,
                        height: int = 240) -> tuple[float, int]:
    """Fraction of bunch ``bunch``'s peduncle pixels visible from ``camera``, and the count of
    its pixels with nothing in front (0 pixels: out of view, fraction 0)."""
    full = sim.render_segmentation(camera, width, height)
    alone = sim.render_segmentation(camera, width, height, only="peduncle")
    total = int(alone.mask(SEG_PEDUNCLE, bunch).sum())
    if total == 0:
        return 0.0, 0
    seen = int(full.mask(SEG_PEDUNCLE, bunch).sum())
    return seen / total, total


def command(velocities: ArrayLike | None = None, *, grippers: Mapping[str, bool] | None = None,
            scissors: Mapping[str, bool] | None = None) -> RobotCommand:
    """Shorthand for a RobotCommand."""
    v = np.zeros(N_JOINTS) if velocities is None else as_vector("joint_velocities",
                                                                velocities, N_JOINTS)
    return RobotCommand(v, dict(grippers or {}), dict(scissors or {}))

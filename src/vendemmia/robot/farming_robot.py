"""The CANOPIES Farming Robot as MJCF, written from primitive geoms (paper Section III-A).

One module (≈ 420 lines) on purpose: the robot's numbers (dimensions, limits, gains, the
tool's geometry) and the MJCF written from them are read side by side, each number next to
the geometry it sets.

Kinematic structure: a tracked mobile base (modelled as planar x, y, yaw joints; the tracks'
no-sideways-slip constraint is a task of the controller), a torso with a revolute (yaw) and a
prismatic (lift) joint, two 7-DoF arms each with a wrist force/torque sensor, a wrist RGB-D
camera, a two-finger gripper, scissors and a tool centre point (TCP) site, and a 2-DoF
pan/tilt head carrying the head RGB-D camera. n = 3 + 2 + 2·7 + 2 = 21 controlled joints.

Numbers follow a TIAGo++-like build (design notes): torso lift 0–0.35 m, arm mounts ±0.19 m
lateral, reach ≈ 0.85 m, the arm joint and velocity limits of that arm, head pan ±1.309 rad,
tilt −1.047..0.785 rad, and D435-like cameras (vertical field of view 42.5°, fy ≈ 615 px at
640×480).

Frames: world z up; the base's +x is its forward direction. At zero arm angles an arm points
along the torso's +x; each TCP frame has +x along the approach direction (out of the palm),
+y along the finger closing direction and +z completing the right-handed frame. The cameras
look along their body's +x (MuJoCo cameras look along their own −z; ``xyaxes`` handles it).

Contacts: every link of the robot (arms, wrists, cameras, palms, fingers, scissors, torso,
head) collides with what a scene marks as structure (``COLLIDE_STRUCTURE``: ground, posts,
crate), bunches (``COLLIDE_BUNCH``) and plant (``COLLIDE_PLANT``: canes, wires); the robot's
links do not collide with each other (the bits of ``contype``/``conaffinity`` leave them out).
The base collides through one invisible hull (group 1) that clears the ground by 5 cm: the
tracks' contact with the ground is the planar joints, not a contact. Arms, torso and head are
gravity-compensated; every controlled joint is driven by a velocity actuator whose control
range is the joint's velocity limit.

The tool (TCP frame: +x approach, out of the palm; +y the fingers' closing direction; +z
completing). The fingers span x ∈ [FT_TO_TCP − JAW_DEPTH, FT_TO_TCP] of the gripper body,
the TCP at the fingertips; between the open fingers the closing volume is, in the TCP frame,
x ∈ [−JAW_DEPTH, 0], |y| ≤ JAW_HALF_OPENING, |z| ≤ JAW_HALF_HEIGHT. The blade site lies
BLADE_OFFSET along +z of the TCP; the blades close in the plane z = BLADE_OFFSET over
x ∈ [−JAW_DEPTH, BLADE_REACH], |y| ≤ JAW_HALF_OPENING. ``vendemmia.robot.tool`` turns these
into the pose that puts a stem between the jaws with the blades' plane through a cut point.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from vendemmia.robot.description import ArmDescription, RobotDescription

# Joint limits (rad, or m for the lift) and velocity limits (rad/s or m/s).
ARM_POSITION_LIMITS: tuple[tuple[float, float], ...] = (
    (-1.178, 1.571),
    (-1.178, 1.571),
    (-0.785, 3.927),
    (-0.393, 2.356),
    (-2.094, 2.094),
    (-1.414, 1.414),
    (-2.094, 2.094),
)
ARM_VELOCITY_LIMITS: tuple[float, ...] = (2.7, 3.66, 4.58, 4.58, 1.95, 1.76, 1.76)
TORSO_LIFT_RANGE = (0.0, 0.35)
TORSO_YAW_RANGE = (-1.571, 1.571)
HEAD_PAN_RANGE = (-1.309, 1.309)
HEAD_TILT_RANGE = (-1.047, 0.785)
BASE_LINEAR_SPEED = 0.5  # m/s
BASE_YAW_RATE = 0.8  # rad/s
TORSO_LIFT_SPEED = 0.07  # m/s
TORSO_YAW_RATE = 0.6  # rad/s
HEAD_RATE = 3.0  # rad/s

# The joints' velocity servos. A geared joint carries its motor's reflected inertia
# (``armature``, kg·m²); the servo's gain kv (N·m·s/rad) is kept below 1.5·I_min/dt, I_min
# the smallest inertia the joint sees over its range (dt = 2 ms): a servo at its torque limit
# is integrated explicitly by MuJoCo, and with a larger gain the joint rings at the step
# rate (a wrist at ±12 rad/s every other step, seen with kv = 800 and I ≈ 0.05).
ARM_ARMATURE: tuple[float, ...] = (1.0, 1.0, 0.5, 0.5, 0.3, 0.3, 0.3)
ARM_SERVO_GAIN: tuple[float, ...] = (740.0, 890.0, 385.0, 520.0, 245.0, 255.0, 245.0)
# The arm motors' peak torques (N·m), a TIAGo arm's (its published joint efforts: shoulder
# 39, elbow 17.86, wrist 3 and 6.6). A servo held at its torque limit is integrated
# explicitly: with a far larger limit, a contact's kick left a wrist ringing at the step rate
# between ±limit (±2 rad/s every other step at 300 N·m), reading ±20 N on the wrist sensor;
# a real motor's limit also bounds what an arm pressed against a cane pushes with.
ARM_TORQUE_LIMITS: tuple[float, ...] = (39.0, 39.0, 17.86, 17.86, 3.0, 6.6, 6.6)
TORSO_YAW_ARMATURE = 1.0
TORSO_YAW_SERVO_GAIN = 1200.0
BASE_YAW_SERVO_GAIN = 12000.0
HEAD_SERVO_GAIN = 40.0

ARM_MOUNT_LATERAL = 0.19  # m, either side of the torso axis
SHOULDER_HEIGHT = 0.62  # m above the lift joint; the lift joint sits 0.42 m above the ground
UPPER_ARM = 0.32  # m
FOREARM = 0.30  # m
WRIST_TO_FT = 0.06  # m, from the last joint to the force/torque sensor
FT_TO_TCP = 0.16  # m, from the sensor to the point between the fingertips
GRIPPER_MASS = 0.8  # kg beyond the force/torque sensor (palm, fingers, scissors)
# The travel of the finger and scissors servos (m, rad; 0 open, the end closed). The joints'
# stops lie a little beyond both ends, so that a servo at either end holds its joint off the
# stop: the physics then has no limit constraint to solve at rest (a step with no constraint
# at all is ≈ 20 % cheaper).
FINGER_TRAVEL = 0.028
# The tool's geometry (m, TCP frame; see the module docstring).
JAW_DEPTH = 0.06  # the fingers' length along x, from the fingertips (the TCP) to the palm's side
JAW_HALF_HEIGHT = 0.012  # half the fingers' height along z
FINGER_HALF_THICKNESS = 0.006  # half a finger's thickness along y
JAW_HALF_OPENING = 0.024  # the open fingers' inner faces at y = ±JAW_HALF_OPENING
BLADE_OFFSET = 0.015  # the blade site along +z of the TCP: the plane the blades close in
BLADE_REACH = 0.01  # the blades reach this far beyond the fingertips along x
GRIP_DEPTH = 0.015  # where ``tool.cut_pose`` puts the stem: this far inside the fingertips
# Tolerances of the grasp and cut rules (``WorldConfig``): the margin around the closing volume
# or cutting region a stem may lie in, at most TOOL_MARGIN_MAX, and the largest angle between
# the stem and the TCP's z axis (the jaws' and blades' plane normal), at most TOOL_ANGLE_MAX.
TOOL_MARGIN = 0.002
TOOL_MARGIN_MAX = 0.005
TOOL_ANGLE = 0.5  # rad (≈ 29°)
TOOL_ANGLE_MAX = 1.0  # rad (≈ 57°)
# Contact bits (``contype``/``conaffinity``) shared with the scenes the robot is placed in.
COLLIDE_STRUCTURE = 1  # ground, posts, crate: bunches and the robot touch them
COLLIDE_BUNCH = 2  # the bunches' collision proxies
COLLIDE_ROBOT = 4  # the robot's links (not each other)
COLLIDE_PLANT = 8  # canes and wires: only the robot touches them (not the scissors' blade,
# which closes through them: a real blade stalls on a cane or cuts it, and the scene does not
# model either; its cut rule still wants the peduncle in the blades' region)
ROBOT_CONAFFINITY = COLLIDE_STRUCTURE | COLLIDE_BUNCH | COLLIDE_PLANT
# The robot's contacts: stiff (time constant 2 physics steps of 2 ms), so that an arm pushing
# with its actuators' full force sinks at most a few millimetres into a post; the other geom's
# solref is mixed in (a cane's softness stays).
ROBOT_SOLREF = "0.004 1"
ROBOT_SOLIMP = "0.95 0.99 0.001"
# The arm joints' mechanical stops, as stiff: an operator can back-drive a wrist past what
# its motor holds (3 N·m), and the stop, not the motor, then stops it; MuJoCo's default stop
# (time constant 10 steps) let such a push sink a wrist 2.2 mrad past its limit. The other
# joints keep the default (stiff finger stops made the fingers stall on guided grips).
JOINT_STOP_SOLREF = "0.004 1"
SCISSORS_TRAVEL = 0.6
FINGER_RANGE = f"-0.002 {FINGER_TRAVEL + 0.002}"
SCISSORS_RANGE = f"-0.05 {SCISSORS_TRAVEL + 0.05}"

CAMERA_FOVY_DEG = 42.5
CAMERA_RESOLUTION = (640, 480)

ARMS = ("left", "right")
ARM_JOINT_COUNT = 7

# A working posture in front of the robot, inside every limit.
NOMINAL_ARM = (0.0, -0.55, 0.0, 1.35, 0.0, -0.55, 0.0)


def arm_joint_names(side: str) -> tuple[str, ...]:
    """Names of the seven joints of arm ``side`` ("left" or "right"), shoulder first."""
    return tuple(f"{side}_arm_{i}" for i in range(1, ARM_JOINT_COUNT + 1))


BASE_JOINTS = ("base_x", "base_y", "base_yaw")
TORSO_JOINTS = ("torso_yaw", "torso_lift")
HEAD_JOINTS = ("head_pan", "head_tilt")
JOINT_NAMES: tuple[str, ...] = (
    BASE_JOINTS + TORSO_JOINTS + arm_joint_names("left") + arm_joint_names("right") + HEAD_JOINTS
)


def _camera_xml(name: str, pos: str) -> str:
    # Camera looking along the parent's +x, image up along the parent's +z.
    return f'<camera name="{name}" pos="{pos}" xyaxes="0 -1 0 0 0 1" fovy="{CAMERA_FOVY_DEG}"/>'


def _gripper_xml(p: str) -> str:
    """The gripper body of arm ``p`` (F/T site, palm, two fingers, scissors, TCP and blade
    sites), indented to sit in the arm's last link."""
    jaw_x = FT_TO_TCP - JAW_DEPTH
    finger_y = JAW_HALF_OPENING + FINGER_HALF_THICKNESS
    finger_size = (JAW_DEPTH / 2, FINGER_HALF_THICKNESS, JAW_HALF_HEIGHT)
    finger = " ".join(f"{v:.4g}" for v in finger_size)
    fingers = ("\n" + " " * 24).join(  # the two fingers, each closing toward y = 0
        f"""<body name="{p}_finger_{f}" pos="{jaw_x:.4f} {side * finger_y:.4f} 0">
                          <joint name="{p}_finger_{f}" type="slide" axis="0 {-side} 0"
                                 range="{FINGER_RANGE}"
                                 damping="2" armature="0.01"/>
                          <geom type="box" pos="{finger_size[0]} 0 0" size="{finger}"
                                rgba="0.6 0.6 0.6 1" mass="0.05"/>
                        </body>""" for f, side in (("a", 1), ("b", -1)))
    return f"""<body name="{p}_gripper" pos="{WRIST_TO_FT} 0 0" gravcomp="1">
                        <site name="{p}_ft" size="0.01" rgba="1 0.5 0 1"/>
                        <geom type="box" pos="0.04 0 0" size="0.04 0.05 0.03"
                              rgba="0.15 0.35 0.15 1" mass="{GRIPPER_MASS - 0.2}"/>
                        {fingers}
                        <body name="{p}_scissors" pos="0.1 0 0.022">
                          <joint name="{p}_scissors" type="hinge" axis="0 0 1"
                                 range="{SCISSORS_RANGE}"
                                 damping="0.5" armature="0.01"/>
                          <geom type="box" pos="0.035 0 0" size="0.035 0.002 0.004"
                                rgba="0.85 0.85 0.9 1" mass="0.1"
                                conaffinity="{COLLIDE_STRUCTURE | COLLIDE_BUNCH}"/>
                        </body>
                        <site name="{p}_tcp" pos="{FT_TO_TCP} 0 0" size="0.008" rgba="1 0 0 1"/>
                        <site name="{p}_blade" pos="{FT_TO_TCP} 0 {BLADE_OFFSET}" size="0.006"
                              rgba="0 0 1 1"/>
                      </body>"""


def _arm_xml(side: str) -> str:
    sign = 1.0 if side == "left" else -1.0
    j = arm_joint_names(side)
    lim = ARM_POSITION_LIMITS
    p = side
    stop = JOINT_STOP_SOLREF
    return f"""
      <body name="{p}_arm_mount" pos="0.05 {sign * ARM_MOUNT_LATERAL:.3f} {SHOULDER_HEIGHT}"
            gravcomp="1">
        <geom type="cylinder" size="0.055 0.04" rgba="0.25 0.25 0.28 1" mass="1.0"/>
        <body name="{p}_arm_link1" gravcomp="1">
          <joint name="{j[0]}" armature="{ARM_ARMATURE[0]}" solreflimit="{stop}"
                 axis="0 0 1" range="{lim[0][0]} {lim[0][1]}"/>
          <geom type="cylinder" size="0.05 0.05" pos="0 0 0" rgba="0.8 0.8 0.82 1" mass="1.2"/>
          <body name="{p}_arm_link2" gravcomp="1">
            <joint name="{j[1]}" armature="{ARM_ARMATURE[1]}" solreflimit="{stop}"
                 axis="0 1 0" range="{lim[1][0]} {lim[1][1]}"/>
            <geom type="sphere" size="0.055" rgba="0.25 0.25 0.28 1" mass="1.0"/>
            <body name="{p}_arm_link3" gravcomp="1">
              <joint name="{j[2]}" armature="{ARM_ARMATURE[2]}" solreflimit="{stop}"
                 axis="1 0 0" range="{lim[2][0]} {lim[2][1]}"/>
              <geom type="capsule" fromto="0.04 0 0 {UPPER_ARM - 0.04} 0 0" size="0.045"
                    rgba="0.8 0.8 0.82 1" mass="1.8"/>
              <body name="{p}_arm_link4" pos="{UPPER_ARM} 0 0" gravcomp="1">
                <joint name="{j[3]}" armature="{ARM_ARMATURE[3]}" solreflimit="{stop}"
                 axis="0 1 0" range="{lim[3][0]} {lim[3][1]}"/>
                <geom type="sphere" size="0.048" rgba="0.25 0.25 0.28 1" mass="0.8"/>
                <body name="{p}_arm_link5" gravcomp="1">
                  <joint name="{j[4]}" armature="{ARM_ARMATURE[4]}" solreflimit="{stop}"
                 axis="1 0 0" range="{lim[4][0]} {lim[4][1]}"/>
                  <geom type="capsule" fromto="0.04 0 0 {FOREARM - 0.04} 0 0" size="0.04"
                        rgba="0.8 0.8 0.82 1" mass="1.2"/>
                  <body name="{p}_arm_link6" pos="{FOREARM} 0 0" gravcomp="1">
                    <joint name="{j[5]}" armature="{ARM_ARMATURE[5]}" solreflimit="{stop}"
                 axis="0 1 0" range="{lim[5][0]} {lim[5][1]}"/>
                    <geom type="sphere" size="0.04" rgba="0.25 0.25 0.28 1" mass="0.5"/>
                    <body name="{p}_arm_link7" gravcomp="1">
                      <joint name="{j[6]}" armature="{ARM_ARMATURE[6]}" solreflimit="{stop}"
                 axis="1 0 0" range="{lim[6][0]} {lim[6][1]}"/>
                      <geom type="cylinder" fromto="0.0 0 0 {WRIST_TO_FT} 0 0" size="0.035"
                            rgba="0.25 0.25 0.28 1" mass="0.3"/>
                      <body name="{p}_wrist_camera_mount" pos="0.03 0 0.065">
                        <geom type="box" size="0.0125 0.045 0.0125" rgba="0.1 0.1 0.1 1"
                              mass="0.07"/>
                        {_camera_xml(f"{p}_wrist_camera", "0.013 0 0")}
                      </body>
                      {_gripper_xml(p)}
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>"""


@dataclass(frozen=True)
class RobotMjcf:
    """MJCF fragments of the robot, to be placed in a larger scene.

    Attributes:
        body: the robot's top-level ``<body>`` element (goes in ``<worldbody>``).
        actuators: the contents of ``<actuator>``.
        sensors: the contents of ``<sensor>``.
        defaults: the contents of ``<default>`` (a default class named ``robot``).
    """

    body: str
    actuators: str
    sensors: str
    defaults: str

    def standalone_xml(self) -> str:
        """A complete model: the robot alone on a floor, for kinematics and tests."""
        return f"""<mujoco model="farming_robot">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>{self.defaults}</default>
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="5 5 0.1" rgba="0.4 0.35 0.3 1"/>
    {self.body}
  </worldbody>
  <actuator>{self.actuators}</actuator>
  <sensor>{self.sensors}</sensor>
</mujoco>"""


def farming_robot_mjcf() -> RobotMjcf:
    """Return the MJCF fragments of the farming robot (see the module docstring)."""
    defaults = f"""
    <default class="robot">
      <joint damping="0" armature="0.05" limited="auto"/>
      <geom contype="{COLLIDE_ROBOT}" conaffinity="{ROBOT_CONAFFINITY}" group="2"
            solref="{ROBOT_SOLREF}" solimp="{ROBOT_SOLIMP}"/>
      <site group="3"/>
    </default>"""
    return RobotMjcf(
        body=_robot_body_xml(),
        actuators="\n    ".join(_actuators_xml()),
        sensors="\n    ".join(_sensors_xml()),
        defaults=defaults,
    )


def _robot_body_xml() -> str:
    """The robot's top-level ``<body>``: base, torso, head and both arms."""
    return f"""
  <body name="base" childclass="robot">
    <joint name="base_x" type="slide" axis="1 0 0"/>
    <joint name="base_y" type="slide" axis="0 1 0"/>
    <joint name="base_yaw" type="hinge" axis="0 0 1"/>
    <geom type="box" pos="0 0 0.2" size="0.42 0.3 0.13" rgba="0.85 0.45 0.1 1" mass="120"
          contype="0" conaffinity="0"/>
    <geom type="box" pos="0 0.33 0.12" size="0.45 0.07 0.12" rgba="0.12 0.12 0.12 1" mass="15"
          contype="0" conaffinity="0"/>
    <geom type="box" pos="0 -0.33 0.12" size="0.45 0.07 0.12" rgba="0.12 0.12 0.12 1"
          mass="15" contype="0" conaffinity="0"/>
    <geom name="base_hull" type="box" pos="0 0 0.19" size="0.45 0.4 0.14" group="1"
          mass="0" rgba="0.5 0.5 0.5 0.3"/>
    <body name="torso_base" pos="0 0 0.33" gravcomp="1">
      <joint name="torso_yaw" type="hinge" axis="0 0 1" armature="{TORSO_YAW_ARMATURE}"
             range="{TORSO_YAW_RANGE[0]} {TORSO_YAW_RANGE[1]}"/>
      <geom type="cylinder" pos="0 0 0.05" size="0.13 0.05" rgba="0.3 0.3 0.32 1" mass="8"/>
      <body name="torso" pos="0 0 0.09" gravcomp="1">
        <joint name="torso_lift" type="slide" axis="0 0 1"
               range="{TORSO_LIFT_RANGE[0]} {TORSO_LIFT_RANGE[1]}"/>
        <geom type="box" pos="0 0 0.36" size="0.1 0.14 0.3" rgba="0.9 0.9 0.92 1" mass="12"/>
        <geom type="box" pos="0.05 0 {SHOULDER_HEIGHT}" size="0.06 0.2 0.05"
              rgba="0.3 0.3 0.32 1" mass="2"/>
        <body name="head" pos="0.02 0 0.8" gravcomp="1">
          <joint name="head_pan" axis="0 0 1" range="{HEAD_PAN_RANGE[0]} {HEAD_PAN_RANGE[1]}"/>
          <geom type="cylinder" size="0.03 0.04" rgba="0.3 0.3 0.32 1" mass="0.3"/>
          <body name="head_tilt_link" pos="0 0 0.08" gravcomp="1">
            <joint name="head_tilt" axis="0 1 0"
                   range="{HEAD_TILT_RANGE[0]} {HEAD_TILT_RANGE[1]}"/>
            <geom type="box" pos="0.02 0 0" size="0.07 0.1 0.06" rgba="0.9 0.9 0.92 1"
                  mass="1.0"/>
            <geom type="box" pos="0.09 0 0" size="0.0125 0.045 0.0125" rgba="0.1 0.1 0.1 1"
                  mass="0.07"/>
            {_camera_xml("head_camera", "0.103 0 0")}
            <site name="head_camera" pos="0.103 0 0" size="0.01"/>
          </body>
        </body>
        {_arm_xml("left")}
        {_arm_xml("right")}
      </body>
    </body>
  </body>"""


def _actuators_xml() -> list[str]:
    """One velocity actuator per controlled joint, then each arm's finger and scissors
    position servos."""
    actuators = []
    base_rates = {"base_x": BASE_LINEAR_SPEED, "base_y": BASE_LINEAR_SPEED,
                  "base_yaw": BASE_YAW_RATE}
    gains = {"base_x": 20000.0, "base_y": 20000.0, "base_yaw": BASE_YAW_SERVO_GAIN}
    for name, rate in base_rates.items():
        actuators.append(_velocity_actuator(name, rate, gains[name], 5000.0))
    actuators.append(_velocity_actuator("torso_yaw", TORSO_YAW_RATE, TORSO_YAW_SERVO_GAIN,
                                        2000.0))
    actuators.append(_velocity_actuator("torso_lift", TORSO_LIFT_SPEED, 20000.0, 4000.0))
    for side in ARMS:
        for name, rate, kv, torque in zip(arm_joint_names(side), ARM_VELOCITY_LIMITS,
                                          ARM_SERVO_GAIN, ARM_TORQUE_LIMITS, strict=True):
            actuators.append(_velocity_actuator(name, rate, kv, torque))
    for name in HEAD_JOINTS:
        actuators.append(_velocity_actuator(name, HEAD_RATE, HEAD_SERVO_GAIN, 20.0))
    for side in ARMS:
        # Position servos: ctrl 0 = open, the end of the servo's travel = closed. Each finger
        # has its own servo, commanded alike (``{side}_gripper`` and ``{side}_gripper_b``),
        # without a coupling constraint: free, they move as one; a finger that touches
        # something stops on its own, as a real finger would.
        for actuator, finger in ((f"{side}_gripper", "a"), (f"{side}_gripper_b", "b")):
            actuators.append(
                f'<position name="{actuator}" joint="{side}_finger_{finger}" kp="400" '
                f'ctrlrange="0 {FINGER_TRAVEL}" forcerange="-40 40"/>'
            )
        actuators.append(
            f'<position name="{side}_scissors" joint="{side}_scissors" kp="20" '
            f'ctrlrange="0 {SCISSORS_TRAVEL}" forcerange="-10 10"/>'
        )
    return actuators


def _sensors_xml() -> list[str]:
    """Each arm's wrist force and torque, then every joint's position and velocity."""
    sensors = []
    for side in ARMS:
        sensors.append(f'<force name="{side}_wrist_force" site="{side}_ft"/>')
        sensors.append(f'<torque name="{side}_wrist_torque" site="{side}_ft"/>')
    for name in JOINT_NAMES:
        sensors.append(f'<jointpos name="{name}_pos" joint="{name}"/>')
        sensors.append(f'<jointvel name="{name}_vel" joint="{name}"/>')
    return sensors


def _velocity_actuator(joint: str, limit: float, kv: float, force: float) -> str:
    return (
        f'<velocity name="{joint}" joint="{joint}" kv="{kv}" ctrlrange="{-limit} {limit}" '
        f'forcerange="{-force} {force}"/>'
    )


def farming_robot_description() -> RobotDescription:
    """The controller's view of the farming robot: 21 joints, two arms, a head camera."""
    arms = tuple(
        ArmDescription(
            name=side,
            tcp_site=f"{side}_tcp",
            ft_site=f"{side}_ft",
            force_sensor=f"{side}_wrist_force",
            torque_sensor=f"{side}_wrist_torque",
            camera=f"{side}_wrist_camera",
            gripper_actuator=f"{side}_gripper",
            scissors_actuator=f"{side}_scissors",
        )
        for side in ARMS
    )
    posture: dict[str, float] = {"torso_lift": 0.15, "head_tilt": 0.35}
    for side in ARMS:
        for name, value in zip(arm_joint_names(side), NOMINAL_ARM, strict=True):
            posture[name] = value
    return RobotDescription(
        joints=JOINT_NAMES,
        arms=arms,
        planar_base=BASE_JOINTS,
        head_camera_site="head_camera",
        head_camera="head_camera",
        nominal_posture=posture,
    )


def farming_robot_model() -> mujoco.MjModel:
    """Compile the farming robot alone on a floor (for kinematics, tests and benchmarks)."""
    return mujoco.MjModel.from_xml_string(farming_robot_mjcf().standalone_xml())

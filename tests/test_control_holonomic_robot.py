"""A second robot as a user brings it: position actuators (no velocity limits in its MJCF),
given velocity limits per joint name, on a holonomic planar base (x, y and yaw all free)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from kinematic_loop import run_loop, tcp_positions
from vendemmia.control import SharedController
from vendemmia.errors import ConfigurationError
from vendemmia.robot import ArmDescription, RobotDescription
from vendemmia.types import ArmMode

JOINTS = ("base_x", "base_y", "base_yaw", "j1", "j2", "j3", "j4", "j5", "j6")
ROBOT_XML = """
<mujoco model="omni_arm">
  <compiler angle="radian"/>
  <worldbody>
    <body name="base" pos="0 0 0.15">
      <joint name="base_x" type="slide" axis="1 0 0" range="-5 5"/>
      <joint name="base_y" type="slide" axis="0 1 0" range="-5 5"/>
      <joint name="base_yaw" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.3 0.25 0.1" mass="30"/>
      <body name="l1" pos="0.1 0 0.15">
        <joint name="j1" axis="0 0 1" range="-2.9 2.9"/>
        <geom type="cylinder" size="0.05 0.05" mass="2"/>
        <body name="l2" pos="0 0 0.1">
          <joint name="j2" axis="0 1 0" range="-1.6 1.6"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.35" size="0.04" mass="2"/>
          <body name="l3" pos="0 0 0.35">
            <joint name="j3" axis="0 1 0" range="-2.6 0.2"/>
            <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.035" mass="1.5"/>
            <body name="l4" pos="0.3 0 0">
              <joint name="j4" axis="1 0 0" range="-2.9 2.9"/>
              <geom type="capsule" fromto="0 0 0 0.08 0 0" size="0.03" mass="0.6"/>
              <body name="l5" pos="0.08 0 0">
                <joint name="j5" axis="0 1 0" range="-2.0 2.0"/>
                <geom type="sphere" size="0.035" mass="0.4"/>
                <body name="l6" pos="0.05 0 0">
                  <joint name="j6" axis="1 0 0" range="-2.9 2.9"/>
                  <geom type="box" size="0.03 0.03 0.02" mass="0.3"/>
                  <site name="tool" pos="0.08 0 0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position joint="base_x" kp="500"/> <position joint="base_y" kp="500"/>
    <position joint="base_yaw" kp="500"/>
    <position joint="j1" kp="100"/> <position joint="j2" kp="100"/>
    <position joint="j3" kp="100"/> <position joint="j4" kp="50"/>
    <position joint="j5" kp="50"/> <position joint="j6" kp="50"/>
  </actuator>
</mujoco>
"""
LIMITS = {"base_x": 0.5, "base_y": 0.5, "base_yaw": 0.8, "j1": 1.5, "j2": 1.5, "j3": 1.5,
          "j4": 2.0, "j5": 2.0, "j6": 2.0}
NOMINAL = {"j2": 0.4, "j3": -1.4, "j5": 0.9}


def _description(base_motion: str) -> RobotDescription:
    return RobotDescription(
        joints=JOINTS,
        arms=(ArmDescription("tool", tcp_site="tool"),),
        planar_base=("base_x", "base_y", "base_yaw"),
        base_motion=base_motion,
        nominal_posture=NOMINAL,
    )


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_string(ROBOT_XML)


@pytest.fixture()
def holonomic(model, engine):
    return SharedController(model, _description("holonomic"), velocity_limits=LIMITS,
                            engine=engine)


def test_position_actuators_need_named_velocity_limits(model):
    with pytest.raises(ConfigurationError, match="mapping of joint name to limit") as excinfo:
        SharedController(model, _description("holonomic"))
    assert "base_x" in str(excinfo.value)
    partial = {name: limit for name, limit in LIMITS.items() if name != "j6"}
    with pytest.raises(ConfigurationError, match=r"no limit for \['j6'\]"):
        SharedController(model, _description("holonomic"), velocity_limits=partial)
    with pytest.raises(ConfigurationError, match="'elbow' is not a controlled joint"):
        SharedController(model, _description("holonomic"), velocity_limits={"elbow": 1.0})
    with pytest.raises(ConfigurationError, match="base_motion"):
        _description("legs")


def test_admittance_settles_at_f_over_kp_within_the_limits(holonomic):
    ctrl = holonomic
    q0 = ctrl.kinematics.nominal_posture.copy()
    ctrl.reset(q0)
    h = np.array([[-10.0, 0.0, 0.0, 0.0, 0.0, 0.0]])  # f_ext = +10 N along x
    qs, commands, outs = run_loop(ctrl, q0, 2000, lambda k, q: {"wrenches": h})
    assert all(out.ok for out in outs)
    x = tcp_positions(ctrl, qs, 0)[:, 0]
    assert x[-1] - x[0] == pytest.approx(10.0 / 800.0, rel=0.02)
    lim = ctrl.kinematics.limits
    assert (qs >= lim.position_lower - 1e-9).all() and (qs <= lim.position_upper + 1e-9).all()
    limits = np.array([LIMITS[name] for name in JOINTS])
    assert (np.abs(commands) <= limits + 1e-9).all()
    np.testing.assert_array_equal(lim.velocity_upper, limits)


def test_the_holonomic_base_moves_sideways_and_the_tracked_one_does_not(model, holonomic):
    tracked = SharedController(model, _description("tracked"), velocity_limits=LIMITS,
                               engine=holonomic.engine_name)
    h = np.array([[0.0, -20.0, 0.0, 0.0, 0.0, 0.0]])  # f_ext = +20 N along y, sideways
    lateral = {}
    for name, ctrl in (("holonomic", holonomic), ("tracked", tracked)):
        q0 = ctrl.kinematics.nominal_posture.copy()
        ctrl.reset(q0)
        inputs = {"wrenches": h, "modes": {"tool": ArmMode.HAND_GUIDING}}
        qs, commands, outs = run_loop(ctrl, q0, 400, lambda k, q, inputs=inputs: inputs)
        assert all(out.ok for out in outs)
        yaw = qs[:-1, 2]  # the base's velocity across its heading, at each tick
        lateral[name] = np.abs(-np.sin(yaw) * commands[:, 0] + np.cos(yaw) * commands[:, 1])
    assert lateral["holonomic"].max() > 1e-3
    assert lateral["tracked"].max() < 1e-9

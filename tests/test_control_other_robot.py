"""The controller runs unchanged on a different MJCF robot: one 7-DoF arm on a fixed base."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from kinematic_loop import run_loop, tcp_positions
from vendemmia.control import SharedController
from vendemmia.robot import ArmDescription, RobotDescription
from vendemmia.types import ArmMode

ARM_XML = """
<mujoco model="single_arm">
  <compiler angle="radian"/>
  <worldbody>
    <body name="l0" pos="0 0 0.3">
      <joint name="j1" axis="0 0 1" range="-2.9 2.9"/>
      <geom type="cylinder" size="0.06 0.1" mass="3"/>
      <body name="l1" pos="0 0 0.2">
        <joint name="j2" axis="0 1 0" range="-1.8 1.8"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.05" mass="2"/>
        <body name="l2" pos="0 0 0.3">
          <joint name="j3" axis="0 0 1" range="-2.9 2.9"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.04" mass="1"/>
          <body name="l3" pos="0 0 0.1">
            <joint name="j4" axis="0 -1 0" range="-3.0 -0.07"/>
            <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.04" mass="1.5"/>
            <body name="l4" pos="0.3 0 0">
              <joint name="j5" axis="1 0 0" range="-2.9 2.9"/>
              <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.035" mass="0.8"/>
              <body name="l5" pos="0.1 0 0">
                <joint name="j6" axis="0 1 0" range="-0.1 3.7"/>
                <geom type="sphere" size="0.04" mass="0.5"/>
                <body name="l6" pos="0.05 0 0">
                  <joint name="j7" axis="1 0 0" range="-2.9 2.9"/>
                  <geom type="box" size="0.03 0.04 0.02" mass="0.4"/>
                  <site name="flange" pos="0.1 0 0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def arm():
    model = mujoco.MjModel.from_xml_string(ARM_XML)
    description = RobotDescription(
        joints=tuple(f"j{i}" for i in range(1, 8)),
        arms=(ArmDescription("tool", tcp_site="flange"),),
        nominal_posture={"j2": 0.3, "j4": -1.6, "j6": 1.6},
    )
    return model, description


def test_push_and_limits_on_a_single_arm(arm, engine):
    model, description = arm
    ctrl = SharedController(model, description, velocity_limits=np.full(7, 2.0),
                            engine=engine)
    q0 = ctrl.kinematics.nominal_posture.copy()
    ctrl.reset(q0)
    h = np.array([[0.0, 0.0, -10.0, 0.0, 0.0, 0.0]])  # f_ext = +10 N along z

    qs, commands, outs = run_loop(ctrl, q0, 1500, lambda k, q: {"wrenches": h})
    z = tcp_positions(ctrl, qs, 0)[:, 2]
    assert all(o.ok for o in outs)
    assert z[-1] - z[0] == pytest.approx(10.0 / 800.0, rel=0.02)
    assert [r.name for r in outs[-1].hqp.levels] == ["interaction", "redundancy"]
    lim = ctrl.kinematics.limits
    assert (qs >= lim.position_lower - 1e-9).all() and (qs <= lim.position_upper + 1e-9).all()
    assert (np.abs(commands) <= 2.0 + 1e-9).all()


def test_hand_guiding_on_a_single_arm(arm, engine):
    model, description = arm
    ctrl = SharedController(model, description, velocity_limits=np.full(7, 2.0),
                            engine=engine)
    q0 = ctrl.kinematics.nominal_posture.copy()
    ctrl.reset(q0)
    h = np.array([[0.0, -10.0, 0.0, 0.0, 0.0, 0.0]])  # f_ext = +10 N along y
    qs, _, _ = run_loop(
        ctrl, q0, 500, lambda k, q: {"wrenches": h, "modes": {"tool": ArmMode.HAND_GUIDING}}
    )
    y = tcp_positions(ctrl, qs, 0)[:, 1]
    speed = np.diff(y[-100:]).mean() / ctrl.config.dt
    assert speed == pytest.approx(10.0 / 253.0, rel=0.02)

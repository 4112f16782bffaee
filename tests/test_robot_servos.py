"""The joints' velocity servos stay stable when integrated explicitly (at their torque
limit): kv·dt/I < 2 for every controlled joint, over random configurations."""

from __future__ import annotations

import mujoco
import numpy as np

from vendemmia.robot import farming_robot_model
from vendemmia.robot.farming_robot import JOINT_NAMES


def test_every_servo_gain_is_below_the_explicit_stability_bound():
    model = farming_robot_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    dofs = [model.jnt_dofadr[model.joint(n).id] for n in JOINT_NAMES]
    gains = np.array([model.actuator_gainprm[model.actuator(n).id, 0] for n in JOINT_NAMES])
    mass = np.zeros((model.nv, model.nv))
    worst = np.zeros(len(JOINT_NAMES))
    for _ in range(200):
        for j in range(model.njnt):
            if model.jnt_limited[j]:
                lo, hi = model.jnt_range[j]
                data.qpos[model.jnt_qposadr[j]] = rng.uniform(lo, hi)
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, mass)
        worst = np.maximum(worst, gains * model.opt.timestep / np.diag(mass)[dofs])
    assert worst.max() < 2.0, dict(zip(JOINT_NAMES, worst.round(2), strict=True))


def test_a_wrist_back_driven_past_its_motor_stops_at_its_mechanical_stop():
    """A push beyond what the wrist's motor holds (3 N·m) back-drives it; the stiff stop, not
    the motor, stops it, within 1 mrad of its limit (MuJoCo's default stop: 3.6 mrad at
    the impact, 0.75 mrad held, for the same push)."""
    from vendemmia.robot.farming_robot import ARM_TORQUE_LIMITS, arm_joint_names

    model = farming_robot_model()
    data = mujoco.MjData(model)
    name = arm_joint_names("left")[4]
    joint, actuator = model.joint(name).id, model.actuator(name).id
    assert model.actuator_forcerange[actuator, 1] == ARM_TORQUE_LIMITS[4] == 3.0
    upper = model.jnt_range[joint, 1]
    data.qpos[model.jnt_qposadr[joint]] = upper - 0.005
    mujoco.mj_forward(model, data)
    dof = model.jnt_dofadr[joint]
    excess = []
    for _ in range(1000):  # 2 s, the servo commanding rest against 10 N·m
        data.ctrl[:] = 0.0
        data.qfrc_applied[dof] = 10.0
        mujoco.mj_step(model, data)
        excess.append(data.qpos[model.jnt_qposadr[joint]] - upper)
    assert excess[-1] > -1e-3, "the motor (3 N·m) cannot hold 10 N·m: the push reaches the stop"
    assert max(excess) < 1e-3
    assert np.mean(excess[-250:]) < 2e-4  # held at the stop

"""Joint limits hold in closed loop under aggressive targets and wrenches (Eq. 9–12)."""

from __future__ import annotations

import numpy as np

from kinematic_loop import run_loop
from vendemmia.control import SharedController
from vendemmia.geometry import matrix_to_quat, rotation_exp
from vendemmia.types import ArmMode, EndEffectorTarget

TOL = 1e-9


def test_limits_hold_for_10000_aggressive_ticks(farming_model, farming_description, engine):
    ctrl = SharedController(farming_model, farming_description, engine=engine)
    kin = ctrl.kinematics
    q0 = kin.nominal_posture.copy()
    ctrl.reset(q0)
    rng = np.random.default_rng(7)
    lim = kin.limits
    state = {"targets": None, "h": np.zeros((2, 6)), "modes": None, "gaze": None}

    def inputs(k, q):
        if k % 250 == 0:  # a new random, far, fast target every half second
            targets = {}
            for arm in ("left", "right"):
                position = rng.uniform([-0.5, -1.2, 0.2], [1.8, 1.2, 2.6])
                rotation = rotation_exp(rng.normal(size=3) * 2.0)
                targets[arm] = EndEffectorTarget(
                    position,
                    matrix_to_quat(rotation),
                    linear_velocity=rng.normal(size=3) * 2.0,
                    angular_velocity=rng.normal(size=3) * 3.0,
                    linear_acceleration=rng.normal(size=3) * 10.0,
                )
            state["targets"] = targets
            state["modes"] = {
                arm: (ArmMode.HAND_GUIDING if rng.random() < 0.3 else ArmMode.AUTONOMOUS)
                for arm in ("left", "right")
            }
            state["gaze"] = rng.uniform([0.0, -1.0, 0.5], [2.0, 1.0, 2.5])
        if k % 50 == 0:
            state["h"] = rng.normal(size=(2, 6)) * np.array([60, 60, 60, 8, 8, 8])
        return {
            "targets": state["targets"],
            "wrenches": state["h"],
            "modes": state["modes"],
            "gaze_target": state["gaze"],
        }

    qs, commands, outs = run_loop(ctrl, q0, 10_000, inputs)
    assert all(o.ok for o in outs)
    assert (qs >= lim.position_lower - TOL).all()
    assert (qs <= lim.position_upper + TOL).all()
    assert (commands >= lim.velocity_lower - TOL).all()
    assert (commands <= lim.velocity_upper + TOL).all()
    # The test is aggressive: some joints reach their limits and some run at full speed.
    bounded = np.isfinite(lim.position_lower)
    span = (lim.position_upper - lim.position_lower)[bounded]
    closeness = np.minimum(
        qs[:, bounded] - lim.position_lower[bounded], lim.position_upper[bounded] - qs[:, bounded]
    ).min(axis=0)
    assert (closeness < 0.01 * span).sum() >= 3
    assert (np.abs(commands) > 0.95 * lim.velocity_upper).any(axis=0).sum() >= 3
    # The tracked base never slips sideways.
    yaw = qs[:-1, 2]
    lateral = -np.sin(yaw) * commands[:, 0] + np.cos(yaw) * commands[:, 1]
    assert np.abs(lateral).max() < 1e-6


def test_joint_started_outside_its_range_comes_back_within_velocity_limit(
    farming_model, farming_description, engine
):
    ctrl = SharedController(farming_model, farming_description, engine=engine)
    kin = ctrl.kinematics
    lim = kin.limits
    q0 = kin.nominal_posture.copy()
    elbow = farming_description.joints.index("right_arm_4")
    shoulder = farming_description.joints.index("left_arm_2")
    q0[elbow] = lim.position_upper[elbow] + 0.6  # far above: φ·0.6 exceeds its speed
    q0[shoulder] = lim.position_lower[shoulder] - 0.05
    ctrl.reset(q0)
    qs, commands, outs = run_loop(ctrl, q0, 1000)
    assert (np.abs(commands) <= lim.velocity_upper + TOL).all()
    assert outs[0].box_relaxation > 0.0, "the primary task reports its slack"
    assert commands[0, elbow] < 0 and commands[0, shoulder] > 0
    inside = (qs >= lim.position_lower - TOL) & (qs <= lim.position_upper + TOL)
    back = np.argmax(inside[:, elbow])
    assert inside[back:, elbow].all() and inside[-1].all()
    # It returns at the velocity limit while far outside.
    assert commands[0, elbow] == -lim.velocity_upper[elbow]

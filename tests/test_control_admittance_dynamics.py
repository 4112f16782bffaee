"""Closed-loop admittance and hand-guiding dynamics of the shared controller (Eq. 24–27)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from kinematic_loop import run_loop, tcp_positions, tcp_rotations
from vendemmia.control import SharedController
from vendemmia.geometry import rotation_log
from vendemmia.types import ArmMode

PUSH = 10.0  # N
TWIST = 1.0  # N·m
K_P_LIN, K_D_LIN = 800.0, 253.0
K_P_ANG, K_D_ANG = 60.0, 27.0


@pytest.fixture()
def controller(farming_model, farming_description, engine):
    ctrl = SharedController(farming_model, farming_description, engine=engine)
    ctrl.reset(ctrl.kinematics.nominal_posture)
    return ctrl


def constant_wrench(arm: int, wrench_ext: np.ndarray, mode: ArmMode):
    """Inputs applying an external wrench f_ext to one TCP (h = −f_ext)."""
    h = np.zeros((2, 6))
    h[arm] = -wrench_ext

    def inputs(k, q):
        return {"wrenches": h, "modes": {"left": mode, "right": mode}}

    return inputs


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_push_settles_at_f_over_kp_without_overshoot(controller, axis):
    q0 = controller.kinematics.nominal_posture.copy()
    f_ext = np.zeros(6)
    f_ext[axis] = PUSH
    qs, _, _ = run_loop(controller, q0, 1500, constant_wrench(1, f_ext, ArmMode.AUTONOMOUS))
    right = tcp_positions(controller, qs, 1)
    left = tcp_positions(controller, qs, 0)
    displacement = right - right[0]
    expected = PUSH / K_P_LIN  # 12.5 mm
    along = displacement[:, axis]
    assert along[-1] == pytest.approx(expected, rel=0.02)
    assert along.max() <= expected * 1.02
    assert np.all(np.diff(along[:200]) >= -1e-9), "moves along the push from the start"
    others = np.delete(displacement[-1], axis)
    assert np.abs(others).max() < 0.02 * expected
    assert np.abs(left - left[0]).max() < 1e-6, "the other arm holds still"


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_hand_guiding_moves_at_f_over_kd(controller, axis):
    q0 = controller.kinematics.nominal_posture.copy()
    f_ext = np.zeros(6)
    f_ext[axis] = PUSH
    qs, _, _ = run_loop(controller, q0, 600, constant_wrench(1, f_ext, ArmMode.HAND_GUIDING))
    right = tcp_positions(controller, qs, 1)
    left = tcp_positions(controller, qs, 0)
    velocity = np.diff(right, axis=0) / controller.config.dt
    steady = velocity[-100:, axis].mean()
    assert steady == pytest.approx(PUSH / K_D_LIN, rel=0.02)  # 39.5 mm/s
    assert np.abs(np.delete(velocity[-100:].mean(axis=0), axis)).max() < 0.02 * steady
    assert np.abs(left - left[0]).max() < 1e-6


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_torque_settles_at_tau_over_kp(controller, axis):
    q0 = controller.kinematics.nominal_posture.copy()
    f_ext = np.zeros(6)
    f_ext[3 + axis] = TWIST
    qs, _, _ = run_loop(controller, q0, 1500, constant_wrench(1, f_ext, ArmMode.AUTONOMOUS))
    rotations = tcp_rotations(controller, qs, 1)
    angles = np.array([rotation_log(r @ rotations[0].T) for r in rotations])
    expected = TWIST / K_P_ANG
    assert angles[-1, axis] == pytest.approx(expected, rel=0.02)
    assert angles[:, axis].max() <= expected * 1.02
    assert np.abs(np.delete(angles[-1], axis)).max() < 0.02 * expected
    left = tcp_positions(controller, qs, 0)
    assert np.abs(left - left[0]).max() < 1e-6


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_hand_guiding_torque_turns_at_tau_over_kd(controller, axis):
    q0 = controller.kinematics.nominal_posture.copy()
    f_ext = np.zeros(6)
    f_ext[3 + axis] = TWIST
    qs, _, _ = run_loop(controller, q0, 400, constant_wrench(1, f_ext, ArmMode.HAND_GUIDING))
    rotations = tcp_rotations(controller, qs, 1)
    rates = np.array(
        [rotation_log(b @ a.T) for a, b in itertools.pairwise(rotations)]
    ) / controller.config.dt
    assert rates[-50:, axis].mean() == pytest.approx(TWIST / K_D_ANG, rel=0.02)


def test_tracks_a_moving_target(controller):
    """With no wrench, the admittance follows a planned motion closely."""
    from vendemmia.types import EndEffectorTarget

    q0 = controller.kinematics.nominal_posture.copy()
    start = controller.hold_pose("right")
    speed = np.array([0.0, 0.0, 0.05])  # m/s upwards

    def inputs(k, q):
        t = k * controller.config.dt
        target = EndEffectorTarget(
            start.position + speed * t, start.orientation, linear_velocity=speed
        )
        return {"targets": {"right": target}}

    qs, _, _ = run_loop(controller, q0, 1000, inputs)
    right = tcp_positions(controller, qs, 1)
    desired = start.position + speed * (np.arange(len(qs)) * controller.config.dt)[:, None]
    assert np.abs(right[500:] - desired[500:]).max() < 1e-4

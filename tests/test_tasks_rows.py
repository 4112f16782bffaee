"""Rows of the admittance, hand-guiding, posture, gaze and planar-base tasks."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.geometry import matrix_to_quat, rotation_exp
from vendemmia.robot.kinematics import JointLimits, Pose
from vendemmia.tasks import (
    AdmittanceGains,
    AdmittanceTask,
    GazeTask,
    HandGuidingTask,
    PlanarBaseTask,
    PostureTask,
)
from vendemmia.types import EndEffectorTarget

DT = 0.002


def test_admittance_rows_follow_eq_24():
    rng = np.random.default_rng(1)
    gains = AdmittanceGains()
    task = AdmittanceTask(DT, gains)
    jac = rng.normal(size=(6, 9))
    pose = Pose(rng.normal(size=3), rotation_exp(rng.normal(size=3) * 0.3))
    delta = np.array([0.01, -0.02, 0.03])
    target = EndEffectorTarget(
        pose.position + np.array([0.1, 0.0, -0.05]),
        matrix_to_quat(rotation_exp(delta) @ pose.rotation),
        linear_velocity=[0.1, 0.2, 0.3],
        angular_velocity=[0.0, 0.1, 0.0],
        linear_acceleration=[1.0, 0.0, 0.0],
    )
    v_prev = rng.normal(size=6)
    h = rng.normal(size=6)
    rows = task.rows(jac, pose, v_prev, h, target)
    scale = gains.mass / DT + gains.damping
    np.testing.assert_allclose(rows.matrix, scale[:, None] * jac)
    error = np.r_[[0.1, 0.0, -0.05], delta]
    expected = (
        gains.mass * target.acceleration
        + gains.mass / DT * v_prev
        + gains.damping * target.twist
        + gains.stiffness * error
        - h
    )
    np.testing.assert_allclose(rows.target, expected, atol=1e-9)
    np.testing.assert_allclose(task.pose_error(pose, target), error, atol=1e-12)


def test_hand_guiding_is_admittance_without_spring_and_reference():
    rng = np.random.default_rng(2)
    jac = rng.normal(size=(6, 7))
    v_prev, h = rng.normal(size=6), rng.normal(size=6)
    gains = AdmittanceGains()
    hg = HandGuidingTask(DT, gains).rows(jac, v_prev, h)
    free = AdmittanceGains(gains.mass, gains.damping, np.zeros(6))
    pose = Pose(np.zeros(3), np.eye(3))
    adm = AdmittanceTask(DT, free).rows(jac, pose, v_prev, h, EndEffectorTarget.hold([1, 2, 3],
                                                                                      [1, 0, 0, 0]))
    np.testing.assert_allclose(hg.matrix, adm.matrix)
    np.testing.assert_allclose(hg.target, adm.target)


def test_paper_gains_are_critically_damped():
    g = AdmittanceGains()
    np.testing.assert_allclose(g.damping, 2 * np.sqrt(g.mass * g.stiffness), rtol=0.01)
    with pytest.raises(InputError, match="mass") as excinfo:
        AdmittanceGains(mass=np.zeros(6))
    assert excinfo.value.field == "gains.mass"
    with pytest.raises(InputError, match=r"gains\.damping"):
        AdmittanceGains(damping=np.ones(5))


def test_posture_pulls_a_mobile_base_home_or_holds_it_still():
    limits = JointLimits(
        np.array([-np.inf, -1.0]), np.array([np.inf, 1.0]), -np.ones(2), np.ones(2)
    )
    rows = PostureTask([5.0, 0.5], limits, gain=2.0).rows(np.array([0.0, 0.0]))
    np.testing.assert_allclose(rows.target, [10.0, 1.0])
    held = PostureTask([5.0, 0.5], limits, gain=2.0, home_unbounded=False)
    np.testing.assert_allclose(held.rows(np.array([0.0, 0.0])).target, [0.0, 1.0])


def test_planar_base_row_forbids_sideways_motion():
    task = PlanarBaseTask(5, 0, 1, 2)
    yaw = 0.7
    rows = task.rows(np.array([0.0, 0.0, yaw, 0.0, 0.0]))
    forward = np.array([np.cos(yaw), np.sin(yaw), 0, 0, 0])
    sideways = np.array([-np.sin(yaw), np.cos(yaw), 0, 0, 0])
    assert rows.matrix @ forward == pytest.approx([0.0])
    assert rows.matrix @ sideways == pytest.approx([1.0])


def test_gaze_rows_turn_the_camera_toward_the_target():
    # A camera at the origin whose optical axis (+x) must turn toward +y: rotate about +z.
    camera = Pose(np.zeros(3), np.eye(3))
    jac = np.zeros((6, 3))
    jac[3:, :] = np.eye(3)  # three joints rotating about x, y, z
    rows = GazeTask(gain=2.0).rows(jac, camera, np.array([1.0, 1.0, 0.0]))
    omega = np.linalg.lstsq(rows.matrix, rows.target, rcond=None)[0]
    assert omega[2] > 0 and abs(omega[0]) < 1e-12
    assert GazeTask.pointing_error(camera, np.array([1.0, 1.0, 0.0])) == pytest.approx(np.pi / 4)


def test_planar_base_reduction_is_the_constraint_row_held_exactly():
    rng = np.random.default_rng(5)
    task = PlanarBaseTask(6, 1, 2, 3)
    lower, upper = -np.array([1.0, 0.5, 0.4, 0.8, 1, 1]), np.array([1.0, 0.5, 0.4, 0.8, 1, 1])
    for _ in range(200):
        yaw = rng.uniform(-np.pi, np.pi)
        q = np.zeros(6)
        q[3] = yaw
        lo, hi = task.reduce_box(lower, upper, yaw)
        u = rng.uniform(lo, hi)
        qdot = task.expand(u, yaw)
        assert task.rows(q).matrix @ qdot == pytest.approx([0.0], abs=1e-12)
        assert (qdot >= lower - 1e-12).all() and (qdot <= upper + 1e-12).all()
        matrix = rng.normal(size=(4, 6))
        np.testing.assert_allclose(task.reduce_matrix(matrix, yaw) @ u, matrix @ qdot)
    # The reduced box is the largest one: its forward-speed bound touches a base limit.
    lo, hi = task.reduce_box(lower, upper, 0.3)
    edge = task.expand(np.where(np.arange(5) == task.forward_index, hi, 0.0), 0.3)
    assert np.isclose(np.abs(edge[1:3]), upper[1:3]).any()

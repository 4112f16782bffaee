"""The compiled assembly of a tick's hierarchy against the task classes and the kinematics
computed through the Python bindings."""

from __future__ import annotations

import numpy as np

from vendemmia.control import SharedController
from vendemmia.tasks.planar_base import PlanarBaseTask
from vendemmia.types import ArmMode, EndEffectorTarget


def test_rows_are_the_tasks_rows_on_the_reduced_variable(farming_model, farming_description):
    ctrl = SharedController(farming_model, farming_description)
    kin = ctrl.kinematics
    rng = np.random.default_rng(9)
    q = kin.nominal_posture + rng.normal(0.0, 0.1, kin.n)
    ctrl.reset(q)
    wrenches = rng.normal(0.0, 5.0, (2, 6))
    gaze = np.array([1.2, 0.3, 1.1])
    left = EndEffectorTarget(
        ctrl.hold_pose("left").position + 0.05, ctrl.hold_pose("left").orientation,
        linear_velocity=np.array([0.1, 0.0, 0.0]),
    )
    out = ctrl.tick(q, wrenches=wrenches, targets={"left": left},
                    modes={"right": ArmMode.HAND_GUIDING}, gaze_target=gaze)
    assert out.ok
    levels, box = ctrl.last_problem

    # The same rows, built by the task classes from the bindings' kinematics.
    kin.update(q)
    poses = kin.tcp_poses()
    jac = kin.tcp_jacobian()
    base = ctrl.base
    assert isinstance(base, PlanarBaseTask)
    yaw = float(q[base.yaw_index])
    left_rows = ctrl.admittance.rows(jac[:6], poses[0], np.zeros(6), wrenches[0], left)
    right_rows = ctrl.hand_guiding.rows(jac[6:], np.zeros(6), wrenches[1])
    interaction = base.reduce_matrix(np.vstack([left_rows.matrix, right_rows.matrix]), yaw)
    np.testing.assert_allclose(levels[0].eq_matrix, interaction, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        levels[0].eq_target, np.concatenate([left_rows.target, right_rows.target]),
        rtol=1e-12, atol=1e-12,
    )
    site = kin.head_camera_site_id
    gaze_rows = ctrl.gaze.rows(kin.site_jacobian(site), kin.site_pose(site), gaze)
    posture = ctrl.posture.rows(q)
    keep = ctrl.tasks.posture_rows_with_gaze
    weight = ctrl.config.gaze_weight
    redundancy = np.vstack([weight * gaze_rows.matrix, posture.matrix[keep]])
    np.testing.assert_allclose(levels[1].eq_matrix, base.reduce_matrix(redundancy, yaw),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        levels[1].eq_target,
        np.concatenate([weight * gaze_rows.target, posture.target[keep]]), atol=1e-12,
    )
    full_box = ctrl.joint_limits.box(q)
    lower, upper = base.reduce_box(full_box.lower, full_box.upper, yaw)
    np.testing.assert_array_equal(box.lower, lower)
    np.testing.assert_array_equal(box.upper, upper)
    # The command is T u, and the twists are J q̇.
    np.testing.assert_allclose(out.qdot, base.expand(out.hqp.x, yaw), atol=1e-15)
    np.testing.assert_allclose(out.tcp_twists.ravel(), jac @ out.qdot, atol=1e-12)
    np.testing.assert_allclose(out.tcp_poses[0].position, poses[0].position, atol=1e-15)


def test_measured_joint_velocities_give_the_previous_twist(farming_model, farming_description):
    # With q̇ measured, v_p of Eq. 20 is J(q) q̇: the hand-guiding rows' target is then
    # (K_M/Ts) J q̇ − h, on the Jacobian of the bindings.
    ctrl = SharedController(farming_model, farming_description)
    kin = ctrl.kinematics
    rng = np.random.default_rng(10)
    q = kin.nominal_posture + rng.normal(0.0, 0.1, kin.n)
    qdot = rng.normal(0.0, 0.2, kin.n)
    wrenches = rng.normal(0.0, 3.0, (2, 6))
    ctrl.reset(q)
    out = ctrl.tick(q, qdot=qdot, wrenches=wrenches,
                    modes=dict.fromkeys(ctrl.arm_names, ArmMode.HAND_GUIDING))
    assert out.ok
    levels, _ = ctrl.last_problem
    kin.update(q)
    twists = (kin.tcp_jacobian() @ qdot).reshape(2, 6)
    expected = ctrl.hand_guiding.inertia_rate * twists - wrenches
    np.testing.assert_allclose(levels[0].eq_target, expected.ravel(), rtol=1e-12, atol=1e-10)

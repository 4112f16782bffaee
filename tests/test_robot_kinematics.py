"""Kinematics on MuJoCo: Jacobians against finite differences, limits, errors, other robots."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vendemmia.errors import ConfigurationError, InputError
from vendemmia.geometry import rotation_log
from vendemmia.robot import ArmDescription, Kinematics, RobotDescription
from vendemmia.robot.farming_robot import (
    ARM_POSITION_LIMITS,
    ARM_VELOCITY_LIMITS,
    JOINT_NAMES,
)


def random_configuration(kin: Kinematics, rng: np.random.Generator) -> np.ndarray:
    lo = np.where(np.isfinite(kin.limits.position_lower), kin.limits.position_lower, -2.0)
    hi = np.where(np.isfinite(kin.limits.position_upper), kin.limits.position_upper, 2.0)
    return rng.uniform(lo, hi)


def test_farming_robot_has_21_joints_and_paper_limits(farming_model, farming_description):
    kin = Kinematics(farming_model, farming_description)
    assert kin.n == 21
    assert kin.description.joints == JOINT_NAMES
    for side in ("left", "right"):
        for i, ((lo, hi), vmax) in enumerate(
            zip(ARM_POSITION_LIMITS, ARM_VELOCITY_LIMITS, strict=True), start=1
        ):
            j = JOINT_NAMES.index(f"{side}_arm_{i}")
            assert kin.limits.position_lower[j] == pytest.approx(lo)
            assert kin.limits.position_upper[j] == pytest.approx(hi)
            assert kin.limits.velocity_upper[j] == pytest.approx(vmax)
            assert kin.limits.velocity_lower[j] == pytest.approx(-vmax)
    base = [JOINT_NAMES.index(j) for j in ("base_x", "base_y", "base_yaw")]
    assert np.isinf(kin.limits.position_lower[base]).all()
    lift = JOINT_NAMES.index("torso_lift")
    assert (kin.limits.position_lower[lift], kin.limits.position_upper[lift]) == (0.0, 0.35)


def test_stacked_jacobian_matches_finite_differences(farming_model, farming_description):
    kin = Kinematics(farming_model, farming_description)
    rng = np.random.default_rng(3)
    eps = 1e-6
    for _ in range(5):
        q = random_configuration(kin, rng)
        kin.update(q)
        jac = kin.tcp_jacobian().copy()
        assert jac.shape == (12, 21)
        poses = kin.tcp_poses()
        numeric = np.zeros_like(jac)
        for j in range(kin.n):
            dq = np.zeros(kin.n)
            dq[j] = eps
            kin.update(q + dq)
            for k, (p0, p1) in enumerate(zip(poses, kin.tcp_poses(), strict=True)):
                numeric[6 * k : 6 * k + 3, j] = (p1.position - p0.position) / eps
                numeric[6 * k + 3 : 6 * k + 6, j] = (
                    rotation_log(p1.rotation @ p0.rotation.T) / eps
                )
        np.testing.assert_allclose(jac, numeric, atol=2e-5)
        # Eq. 2: the left arm's joints do not move the right TCP and vice versa.
        left = [JOINT_NAMES.index(f"left_arm_{i}") for i in range(1, 8)]
        right = [JOINT_NAMES.index(f"right_arm_{i}") for i in range(1, 8)]
        assert np.abs(jac[6:, left]).max() == 0.0
        assert np.abs(jac[:6, right]).max() == 0.0


def test_errors_name_the_field(farming_model, farming_description):
    kin = Kinematics(farming_model, farming_description)
    with pytest.raises(InputError, match="q"):
        kin.update(np.zeros(20))
    with pytest.raises(InputError, match="q"):
        kin.update(np.full(21, np.nan))
    bad_joint = RobotDescription(
        joints=("nope",), arms=(ArmDescription("left", tcp_site="left_tcp"),)
    )
    with pytest.raises(ConfigurationError, match="joints"):
        Kinematics(farming_model, bad_joint)
    bad_site = RobotDescription(
        joints=("torso_lift",), arms=(ArmDescription("left", tcp_site="missing"),)
    )
    with pytest.raises(ConfigurationError, match="tcp_site"):
        Kinematics(farming_model, bad_site)
    with pytest.raises(ConfigurationError, match="velocity_limits"):
        Kinematics(farming_model, farming_description, velocity_limits=-np.ones(21))


def test_free_joint_is_rejected():
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><freejoint name="f"/><geom size="0.1"/>'
        '<site name="s"/></body></worldbody></mujoco>'
    )
    description = RobotDescription(joints=("f",), arms=(ArmDescription("a", tcp_site="s"),))
    with pytest.raises(ConfigurationError, match="hinge or a slide"):
        Kinematics(model, description, velocity_limits=[1.0])

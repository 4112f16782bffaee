"""Soft limits: the CBF barrier sits a margin inside the rated joint limits, so that a joint
pushed against it by a steady external torque (an operator leaning on the guided arm, a link
pressed against a cane) yields by τ / (k_v φ) and still stays within its rated range."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vendemmia.control import ControllerConfig, SharedController
from vendemmia.errors import InputError
from vendemmia.robot.farming_robot import JOINT_NAMES
from vendemmia.types import ArmMode

JOINT = "left_arm_2"  # a shoulder joint: servo gain 890 N·m·s/rad
PUSH = 30.0  # N·m outward, within what the motor holds (39 N·m)
SECONDS = 3.0


def _pushed_against_upper_limit(model, description, config: ControllerConfig) -> float:
    """Hand-guide the left arm (no wrench at its wrist) with ``PUSH`` on the joint toward its
    upper limit in MuJoCo's dynamics; the largest excess over the rated limit (rad)."""
    data = mujoco.MjData(model)
    ctrl = SharedController(model, description, config=config)
    kin = ctrl.kinematics
    j = JOINT_NAMES.index(JOINT)
    q0 = kin.nominal_posture.copy()
    q0[j] = kin.limits.position_upper[j] - 0.05
    data.qpos[kin.qpos_index] = q0
    mujoco.mj_forward(model, data)
    ctrl.reset(q0)
    actuators = [model.actuator(name).id for name in JOINT_NAMES]
    dof = model.jnt_dofadr[model.joint(JOINT).id]
    modes = {"left": ArmMode.HAND_GUIDING, "right": ArmMode.AUTONOMOUS}
    excess = -np.inf
    for _ in range(int(SECONDS / model.opt.timestep)):
        out = ctrl.tick(data.qpos[kin.qpos_index], data.qvel[kin.dof_index], modes=modes)
        assert out.ok, out.reason
        data.ctrl[actuators] = out.qdot
        data.qfrc_applied[dof] = PUSH
        mujoco.mj_step(model, data)
        excess = max(excess, float(data.qpos[kin.qpos_index[j]] - kin.limits.position_upper[j]))
    return excess


def test_a_joint_pushed_against_its_limit_stays_within_the_rated_range(
        farming_model, farming_description):
    with_margin = _pushed_against_upper_limit(farming_model, farming_description,
                                              ControllerConfig())
    without = _pushed_against_upper_limit(farming_model, farming_description,
                                          ControllerConfig(limit_margin=0.0))
    # The servo's yield: 30 / (890 · 10) = 3.4 mrad beyond the barrier; at the rated limit
    # the joint's mechanical stop takes the rest, a little way into it.
    assert without > 0.0, "without a margin the push holds the joint past its rated limit"
    assert with_margin <= 0.0
    assert with_margin > -ControllerConfig().limit_margin, "it did reach the soft limit"


def test_the_soft_limits_are_the_rated_ones_moved_inside(farming_model, farming_description):
    ctrl = SharedController(farming_model, farming_description)
    rated, soft = ctrl.joint_limits.rated, ctrl.joint_limits.limits
    lift = JOINT_NAMES.index("torso_lift")
    bounded = np.isfinite(rated.position_lower)
    inset = soft.position_lower[bounded] - rated.position_lower[bounded]
    expected = np.where(np.flatnonzero(bounded) == lift, 0.005, 0.02)
    np.testing.assert_allclose(inset, expected)
    np.testing.assert_allclose(rated.position_upper[bounded] - soft.position_upper[bounded],
                               expected)
    assert not np.isfinite(soft.position_lower[~bounded]).any()
    np.testing.assert_array_equal(soft.velocity_upper, rated.velocity_upper)


@pytest.mark.parametrize("field, value", [("limit_margin", -0.01),
                                          ("linear_limit_margin", float("nan")),
                                          ("limit_margin", "0.02")])
def test_a_bad_margin_is_refused_by_name(field, value):
    with pytest.raises(InputError, match=field):
        ControllerConfig(**{field: value})


def test_a_margin_as_wide_as_a_joint_range_is_refused(farming_model, farming_description):
    with pytest.raises(Exception, match="margin"):
        SharedController(farming_model, farming_description,
                         config=ControllerConfig(limit_margin=1.0))

"""CBF joint-limit box (Eq. 9–12)."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.errors import ConfigurationError
from vendemmia.robot.kinematics import JointLimits
from vendemmia.tasks import JointLimitsTask

LIMITS = JointLimits(
    position_lower=np.array([-1.0, 0.0, -np.inf]),
    position_upper=np.array([1.0, 0.35, np.inf]),
    velocity_lower=np.array([-2.0, -0.1, -0.5]),
    velocity_upper=np.array([2.0, 0.1, 0.5]),
)


def test_box_inside_range_is_cbf_band_clipped_to_velocity():
    task = JointLimitsTask(LIMITS, dt=0.002, gain=10.0)
    box = task.box(np.array([0.9, 0.1, 3.0]))
    np.testing.assert_allclose(box.lower, [-2.0, -0.1, -0.5])
    np.testing.assert_allclose(box.upper, [1.0, 0.1, 0.5])  # φ (q_max − q) = 10·0.1
    assert not box.relaxation.any()


def test_box_outside_range_is_consistent_and_reports_slack():
    task = JointLimitsTask(LIMITS, dt=0.002, gain=10.0)
    box = task.box(np.array([1.5, -0.2, 0.0]))
    assert (box.lower <= box.upper).all()
    assert box.upper[0] == -2.0 and box.lower[0] == -2.0  # back at full speed
    assert box.lower[1] == 0.1 and box.upper[1] == 0.1
    np.testing.assert_allclose(box.relaxation[:2], [10 * 0.5 - 2.0, 10 * 0.2 - 0.1])


def test_one_period_never_crosses_a_limit():
    task = JointLimitsTask(LIMITS, dt=0.002, gain=100.0)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        q = rng.uniform([-1, 0, -5], [1, 0.35, 5])
        box = task.box(q)
        for bound in (box.lower, box.upper):
            q_next = q + 0.002 * bound
            assert (q_next[:2] >= LIMITS.position_lower[:2] - 1e-12).all()
            assert (q_next[:2] <= LIMITS.position_upper[:2] + 1e-12).all()


def test_gain_must_keep_phi_ts_below_one():
    with pytest.raises(ConfigurationError, match="gain"):
        JointLimitsTask(LIMITS, dt=0.002, gain=500.0)

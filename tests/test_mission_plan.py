"""Where the harvest puts the tool: the grasp moved down the stem, clear of the cane and of the
berries."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.mission import plan
from vendemmia.robot.farming_robot import BLADE_OFFSET, JAW_HALF_HEIGHT


def _grasp(cut_point):
    return plan.grasp_pose(cut_point, np.array([1.0, 0.0, 0.0]))


def test_the_grasp_goes_the_whole_clearance_down_a_long_stem():
    cut = np.array([0.8, 0.0, 1.40])
    grasp = _grasp(cut)
    top = cut - np.array([0.0, 0.0, 0.07])  # berries begin 7 cm below the cut point
    drop = plan.stem_drop(grasp, top, 0.018, 0.01)
    assert drop == pytest.approx(0.018)
    lowered = plan.down_the_stem(grasp, drop)
    np.testing.assert_allclose(lowered.position, grasp.position - [0.0, 0.0, 0.018])
    np.testing.assert_allclose(lowered.rotation, grasp.rotation)


def test_on_a_short_stem_the_fingers_stay_above_the_berries():
    cut = np.array([0.8, 0.0, 1.40])
    grasp = _grasp(cut)
    top = cut - np.array([0.0, 0.0, 0.045])
    drop = plan.stem_drop(grasp, top, 0.018, 0.01)
    assert 0.0 <= drop < 0.018
    lowest = grasp.position[2] - drop - JAW_HALF_HEIGHT  # the fingers' lower edge
    assert lowest == pytest.approx(top[2] + 0.01)
    assert grasp.position[2] == pytest.approx(cut[2] - BLADE_OFFSET)


def test_no_room_means_no_drop_never_a_rise():
    cut = np.array([0.8, 0.0, 1.40])
    assert plan.stem_drop(_grasp(cut), cut, 0.018, 0.01) == 0.0


def test_a_segment_planned_at_half_speed_stays_within_half_the_limits():
    from vendemmia.mission.config import MotionSettings
    from vendemmia.mission.motion_plan import ArmMotion
    from vendemmia.robot.kinematics import Pose

    settings = MotionSettings()
    start, goal = Pose(np.zeros(3), np.eye(3)), Pose(np.array([0.6, 0.0, 0.0]), np.eye(3))
    durations = {}
    for scale in (1.0, 0.5):
        motion = ArmMotion(settings)
        motion.plan_from("left", start, goal, 0.0, speed_scale=scale)
        times = np.linspace(0.0, motion.end_time, 400)
        speeds = [np.linalg.norm(motion.sample(t).linear_velocity) for t in times]
        assert max(speeds) <= scale * settings.linear_speed + 1e-9
        assert max(speeds) >= 0.99 * scale * settings.linear_speed  # it cruises
        assert np.allclose(motion.sample(motion.end_time).position, goal.position)
        durations[scale] = motion.end_time
    assert durations[0.5] > 1.8 * durations[1.0]


def test_a_transport_segment_cruises_at_the_transport_speed():
    from vendemmia.mission.config import MotionSettings
    from vendemmia.mission.motion_plan import ArmMotion
    from vendemmia.robot.kinematics import Pose

    settings = MotionSettings()
    start, goal = Pose(np.zeros(3), np.eye(3)), Pose(np.array([0.0, -0.8, 0.2]), np.eye(3))
    peaks, durations = {}, {}
    for transport in (False, True):
        motion = ArmMotion(settings)
        motion.plan_from("left", start, goal, 0.0, transport=transport)
        times = np.linspace(0.0, motion.end_time, 400)
        peaks[transport] = max(np.linalg.norm(motion.sample(t).linear_velocity) for t in times)
        durations[transport] = motion.end_time
        assert np.allclose(motion.sample(motion.end_time).position, goal.position)
    assert peaks[False] == pytest.approx(settings.linear_speed, rel=1e-3)
    assert peaks[True] == pytest.approx(settings.transport_speed, rel=1e-3)
    assert durations[True] < 0.7 * durations[False]


@pytest.mark.parametrize("scale", [0.0, -0.5, 1.5, float("nan")])
def test_a_speed_scale_outside_0_1_is_refused_by_name(scale):
    from vendemmia.errors import InputError
    from vendemmia.mission.config import MotionSettings
    from vendemmia.mission.motion_plan import ArmMotion
    from vendemmia.robot.kinematics import Pose

    pose = Pose(np.zeros(3), np.eye(3))
    with pytest.raises(InputError, match="speed_scale"):
        ArmMotion(MotionSettings()).plan_from("left", pose, pose, 0.0, speed_scale=scale)

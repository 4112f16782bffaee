"""The release rule of Section IV: ‖f‖ ≤ 3 N and ‖τ‖ ≤ 1 N·m for more than 3 s, once held."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.mission.config import ReleaseSettings
from vendemmia.mission.release import ReleaseDetector

DT = 0.002


def _feed(detector, start, seconds, wrench):
    """Feed a constant wrench from ``start`` for ``seconds``; the time it fired, or None."""
    t = start
    for _ in range(round(seconds / DT)):
        if detector.update(t, wrench):
            return t
        t += DT
    return None


def _held(detector):
    """The operator grabs and pushes for 1 s (t = 0..1)."""
    assert _feed(detector, 0.0, 1.0, [12.0, 0, 0, 0, 0.5, 0]) is None
    assert detector.armed


def test_fires_after_three_seconds_quiet_and_not_before():
    d = ReleaseDetector()
    _held(d)
    quiet = [1.5, -1.0, 2.0, 0.3, -0.4, 0.5]  # ‖f‖ = 2.7 N, ‖τ‖ = 0.71 N·m
    fired = _feed(d, 1.0, 5.0, quiet)
    assert fired is not None
    assert 3.0 < fired - 1.0 <= 3.0 + 2 * DT


def test_a_spike_restarts_the_count():
    d = ReleaseDetector()
    _held(d)
    quiet = np.zeros(6)
    assert _feed(d, 1.0, 2.5, quiet) is None
    assert _feed(d, 3.5, DT, [0, 0, 3.5, 0, 0, 0]) is None  # one tick above 3 N
    fired = _feed(d, 3.5 + DT, 5.0, quiet)
    assert fired is not None and fired - (3.5 + DT) > 3.0


@pytest.mark.parametrize("wrench", [[3.2, 0, 0, 0, 0, 0], [0, 0, 0, 0, 1.1, 0]])
def test_either_threshold_keeps_it_holding(wrench):
    d = ReleaseDetector()
    _held(d)
    assert _feed(d, 1.0, 5.0, wrench) is None


def test_no_release_before_the_operator_has_held_the_tool():
    d = ReleaseDetector()
    assert _feed(d, 0.0, 10.0, np.zeros(6)) is None
    assert not d.armed


def test_a_burst_shorter_than_a_grab_does_not_arm_it():
    d = ReleaseDetector(ReleaseSettings(grab_time=0.2))
    assert _feed(d, 0.0, 0.15, [9.0, 0, 0, 0, 0, 0]) is None  # 0.15 s of noise above 5 N
    assert not d.armed
    assert _feed(d, 0.15, 10.0, np.zeros(6)) is None  # so the quiet after it is no release
    assert _feed(d, 10.15, 1.0, [12.0, 0, 0, 0, 0.5, 0]) is None  # a real grab arms it
    assert d.armed and _feed(d, 11.15, 5.0, np.zeros(6)) is not None


def test_nan_reading_is_never_quiet():
    d = ReleaseDetector()
    _held(d)
    assert _feed(d, 1.0, 2.0, np.zeros(6)) is None
    assert _feed(d, 3.0, DT, [np.nan] * 6) is None
    fired = _feed(d, 3.0 + DT, 4.0, np.zeros(6))
    assert fired is not None and fired - (3.0 + DT) > 3.0


def test_thresholds_are_configurable():
    d = ReleaseDetector(ReleaseSettings(force_threshold=5.0, torque_threshold=2.0,
                                        hold_time=1.0, grab_force=8.0))
    _held(d)
    fired = _feed(d, 1.0, 3.0, [4.5, 0, 0, 0, 1.5, 0])
    assert fired is not None and 1.0 < fired - 1.0 <= 1.0 + 2 * DT


def test_bad_wrench_shape_names_the_field():
    with pytest.raises(InputError, match="wrench"):
        ReleaseDetector().update(0.0, [1.0, 2.0])


def test_a_gentle_push_arms_it_and_the_drift_at_rest_does_not():
    d = ReleaseDetector()
    assert _feed(d, 0.0, 60.0, [0.3, -0.3, 0.3, 0.05, 0, 0]) is None  # ‖f‖ 0.52 N for 60 s
    assert not d.armed
    assert _feed(d, 60.0, 1.0, [2.0, 1.5, 0, 0, 0.2, 0]) is None  # 2.5 N: the tool is led
    assert d.armed and d.pushing
    fired = _feed(d, 61.0, 5.0, [0.3, 0, 0, 0, 0, 0])
    assert not d.pushing
    # below 3 N is quiet already: the count started when the grab (0.2 s) armed it
    assert fired is not None and 3.0 < fired - 60.2 <= 3.0 + 2 * DT

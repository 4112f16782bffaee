"""Every injected fault class, in a short real harvest run by a campaign: it is recorded with
an outcome, and it never ends in a crash (a NaN command would: the world refuses one), a
failed run or a joint-limit violation."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.camera import CameraIntrinsics, RgbdFrame
from vendemmia.campaign.campaign import run_campaign
from vendemmia.campaign.spec import spec_from_mapping
from vendemmia.mission.config import FaultSettings
from vendemmia.mission.faults import FaultInjector, outcome, world_config_with_faults

OUTCOMES = {"safe_stop", "retry", "help", "bunch_ended", "bunch_lost", "guided", "absorbed",
            "nothing_seen"}
VARIANTS = {
    # scenario, harvest overrides, faults; the outcome each kind must have (None: any)
    "noise": ("visible", {"max_sim_time": 8.0},
              {"wrench_noise": 6.0, "wrench_noise_torque": 0.6, "wrench_noise_start": 5.0,
               "wrench_noise_duration": 1.0}, {"wrench_noise": None}),
    # a few NaN readings are dropped; 50 ms of them stop the robot
    "nan": ("visible", {"max_sim_time": 9.0}, {"wrench_nan_at": 6.0, "wrench_nan_ticks": 3},
            {"wrench_nan": None}),
    "nan_long": ("visible", {"max_sim_time": 9.0},
                 {"wrench_nan_at": 6.0, "wrench_nan_ticks": 100}, {"wrench_nan": "safe_stop"}),
    "bias": ("visible", {"max_sim_time": 12.0},
             {"wrench_bias": [0.0, 0.0, 4.0], "wrench_bias_at": 5.0}, {"wrench_bias": None}),
    "frames": ("visible", {"max_sim_time": 6.0}, {"frame_drop": [1], "depth_invalid": [2]},
               {"frame_lost": None, "depth_invalid": None}),
    "cut": ("visible", {"max_sim_time": 16.0}, {"cut_miss": 0.03, "cut_miss_count": 1},
            {"cut_miss": "retry"}),
    "never": ("occluded", {"max_sim_time": 12.0, "patience": 3.0}, {"operator_never": True},
              {"operator_never": "bunch_ended"}),
    "late": ("occluded", {"max_sim_time": 22.0, "patience": 12.0},
             {"operator_delay": 3.0, "operator_lets_go_after": 1.0},
             {"operator_late": "guided", "operator_lets_go": "guided"}),
}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    folder = tmp_path_factory.mktemp("faults")
    spec = spec_from_mapping({
        "name": "faults", "timeout_s": 300,
        "base": {"harvest": {"max_bunches": 1}},
        "variants": {name: {"harvest": h, "faults": f}
                     for name, (_, h, f, _) in VARIANTS.items()},
        "runs": [{"scenario": s, "seed": 0, "variant": name}
                 for name, (s, *_) in VARIANTS.items()],
    })
    return run_campaign(spec, folder / "store.sqlite", folder, workers=2, plot=False)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_each_fault_ends_in_a_recorded_outcome(campaign, variant):
    scenario, _, _, expected = VARIANTS[variant]
    group = campaign["scenarios"][scenario][variant]
    assert group["runs"] == 1 and group["failed_runs"] == 0, campaign["failures"]
    assert group["joint_limit_violations"] == 0
    assert set(group["faults"]) == set(expected)
    for kind, wanted in expected.items():
        outcomes = group["faults"][kind]["outcomes"]
        assert set(outcomes) <= OUTCOMES
        if wanted is not None:
            assert outcomes == {wanted: 1}


def test_the_campaign_counts_the_faults(campaign):
    assert campaign["failed_runs"] == 0 and campaign["joint_limit_violations"] == 0
    kinds = {k for v in campaign["scenarios"].values() for g in v.values() for k in g["faults"]}
    assert kinds == {k for *_, e in VARIANTS.values() for k in e}
    assert campaign["scenarios"]["visible"]["nan"]["safe_stops"] == 0
    assert campaign["scenarios"]["visible"]["nan_long"]["safe_stops"] == 1


def _frame(k: float) -> RgbdFrame:
    intrinsics = CameraIntrinsics(width=8, height=6, fx=10.0, fy=10.0, cx=4.0, cy=3.0)
    return RgbdFrame(rgb=np.full((6, 8, 3), 100, np.uint8),
                     depth=np.full((6, 8), 1.0, np.float32), intrinsics=intrinsics, time=k)


def test_the_injector_changes_only_what_it_is_told_to():
    clean = FaultInjector(FaultSettings(), seed=0, dt=0.002)
    readings = np.ones((2, 6))
    assert clean.wrenches(1.0, readings) is readings
    frame = _frame(0.0)
    assert clean.frame(frame) is frame and clean.report([]) == []
    faulty = FaultInjector(FaultSettings(wrench_nan_at=1.0, wrench_nan_ticks=2,
                                         wrench_bias=(0.0, 0.0, 2.0), wrench_arms="right",
                                         frame_drop=(2,), depth_invalid=(3,)),
                           seed=0, dt=0.002)
    out = [faulty.wrenches(t, readings) for t in (0.998, 1.0, 1.002, 1.004)]
    assert np.array_equal(out[0][1], [1, 1, 3, 1, 1, 1])
    assert np.array_equal(out[0][0], readings[0])
    assert np.isnan(out[1][1]).all() and np.isnan(out[2][1]).all() and np.isfinite(out[3]).all()
    assert np.isfinite(out[1][0]).all()  # the left wrist is untouched
    assert readings.max() == 1.0  # the world's reading is not modified
    frames = [faulty.frame(_frame(k)) for k in range(3)]
    assert frames[0].rgb.any() and frames[0].depth.any()
    assert not frames[1].rgb.any() and not frames[1].depth.any()
    assert frames[2].rgb.any() and not frames[2].depth.any()
    kinds = [f["kind"] for f in faulty.report([])]
    assert kinds == ["wrench_nan", "wrench_bias", "frame_lost", "depth_invalid"]


def test_operator_faults_configure_the_simulated_operator():
    world = world_config_with_faults(None, FaultSettings(operator_delay=7.0,
                                                         operator_lets_go_after=2.0))
    assert world.operator.reaction_delay == 7.0 and world.operator.patience == 2.0
    never = world_config_with_faults(None, FaultSettings(operator_never=True))
    assert never.operator.reaction_delay >= 1e6


def _t(time, trigger, reason=""):
    return {"time": time, "trigger": trigger, "reason": reason}


def test_outcomes_are_read_from_the_transitions_after_the_fault():
    run = [_t(4.8, "cut_point"), _t(9.8, "closed"), _t(10.7, "cut_failed", "no new load"),
           _t(18.5, "asked"), _t(23.5, "patience_expired", "did not come"),
           _t(30.0, "nothing_left", "2 bunches seen, 0 already attempted"),
           _t(31.0, "safe_stop", "time limit")]
    assert outcome("wrench_noise", 5.0, 6.0, run)[0] == "retry"  # within 5 s of its end
    assert outcome("wrench_noise", 1.0, 2.0, run)[0] == "absorbed"
    assert outcome("cut_miss", 9.8, 9.8, run) == ("retry", "no new load")
    assert outcome("operator_never", 18.5, 18.5, run) == ("bunch_ended", "did not come")
    assert outcome("frame_lost", 2.0, 2.0, run)[0] == "absorbed"  # a cut point all the same
    # A last head scan that saw bunches but had done its share is not the frame's doing.
    assert outcome("depth_invalid", 29.0, 29.0, run)[0] == "absorbed"
    blind = [_t(4.8, "nothing_left", "0 bunches seen, 0 already attempted")]
    assert outcome("depth_invalid", 2.0, 4.0, blind)[0] == "nothing_seen"

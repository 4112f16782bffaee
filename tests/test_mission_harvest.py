"""Whole harvests in the simulated vineyard, and the records they leave.

Each run stops after its first bunch (``max_bunches = 1``) to keep the suite short; the
scenes' first bunch chosen (the nearest) is the scenario's target in the seeds used here.
"""

from __future__ import annotations

import json
import wave

import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.mission.config import HarvestConfig
from vendemmia.mission.console import summary_table
from vendemmia.mission.run import RunOptions, run_harvest
from vendemmia.record import fig5_data, harvest_series, read_bag
from vendemmia.robot.farming_robot import JOINT_NAMES, arm_joint_names
from vendemmia.world.depth_noise import DepthNoiseModel
from vendemmia.world.scenario import generate_scene

PAPER_SEQUENCE = ["head_scan", "move_to_view", "wrist_scan", "ask_help", "hand_guiding",
                  "grasp", "close_gripper", "check_hold", "cut", "lift", "to_container",
                  "open_gripper", "retreat"]


def _config(**harvest) -> HarvestConfig:
    return HarvestConfig.from_mapping({"harvest": {"max_bunches": 1, **harvest}})


def _states(summary) -> list[str]:
    """The states visited, in order, from the first transition's source."""
    t = summary["transitions"]
    return [t[0]["from"], *(r["to"] for r in t)]


def _target_attempt(summary, scenario, seed):
    target = generate_scene(scenario, seed).target
    found = [a for a in summary["attempts"] if a["bunch"] == target]
    assert found, f"the target bunch {target} was not attempted: {summary['attempts']}"
    return found[0]


@pytest.fixture(scope="module")
def occluded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("occluded")
    summary = run_harvest("occluded", 0, _config(), folder,
                          options=RunOptions(record=True, echo=False))
    return folder, summary


def test_occluded_follows_the_papers_sequence(occluded):
    _, s = occluded
    assert s["status"] == "completed", s.get("error")
    assert _states(s)[:len(PAPER_SEQUENCE)] == PAPER_SEQUENCE
    attempt = _target_attempt(s, "occluded", 0)
    assert attempt["bunch"] in s["harvested"]
    assert attempt["cut_source"] == "operator" and attempt["help_requests"] == 1
    assert s["joint_limit_violations"] == 0
    assert s["max_switch_jump_mps"] <= 1e-3
    # The hand-guided cycle is the operator's time, most of it.
    assert s["hand_guiding_s"] > 0.3 * s["cycle_times_s"][0]
    assert s["operator_effort_Ns"] > 0.0 and s["operator_peak_force_N"] > 3.0


def test_the_bag_reads_back_and_agrees_with_the_summary(occluded):
    folder, s = occluded
    bag = read_bag(folder / "bag")
    counts = bag.counts
    for topic in ("/joint_states", "/right/wrench/raw", "/right/wrench/processed",
                  "/right/tcp_pose/actual", "/right/tcp_pose/desired", "/right/mode",
                  "/mission/transitions", "/mission/speech", "/world/events",
                  "/head_camera/color/image_raw", "/head_camera/depth/image_raw",
                  "/right_wrist_camera/color/image_raw", "/perception/detections"):
        assert counts.get(topic, 0) > 0, topic
    assert counts["/mission/transitions"] == len(s["transitions"])
    assert counts["/mission/speech"] == s["help_requests"]
    # Every 5th tick is recorded (100 Hz of the 500 Hz loop).
    assert abs(counts["/joint_states"] - s["ticks"] / 5) <= 2
    transitions = [json.loads(m.data) for m in bag["/mission/transitions"].messages]
    assert [t["target"] for t in transitions] == [t["to"] for t in s["transitions"]]
    modes = [m.data for m in bag["/right/mode"].messages]
    assert "hand_guiding" in modes and modes[-1] == "autonomous"


def test_fig5_is_drawn_from_the_bag(occluded):
    folder, s = occluded
    assert (folder / "fig5.png").read_bytes()[:4] == b"\x89PNG"
    series = harvest_series(folder / "bag")
    names = arm_joint_names("right")
    idx = [JOINT_NAMES.index(n) for n in names]
    lower = np.array([-1.178, -1.178, -0.785, -0.393, -2.094, -1.414, -2.094])
    upper = np.array([1.571, 1.571, 3.927, 2.356, 2.094, 1.414, 2.094])
    data = fig5_data(series, "right", names, lower, upper, np.ones(7))
    np.testing.assert_array_equal(data.wrench, series.arm("right").wrench)
    positions = series.q[:, idx]
    np.testing.assert_allclose(data.position_normalised,
                               2 * (positions - lower) / (upper - lower) - 1)
    (start, stop), = data.hand_guiding
    assert stop - start == pytest.approx(s["hand_guiding_s"], abs=0.05)


def test_the_run_folder_has_its_pictures_and_speech(occluded):
    folder, s = occluded
    for name in ("fig6.png", "state_machine.png", "state_machine.svg"):
        assert (folder / name).stat().st_size > 1000, name
    with wave.open(str(folder / "speech_01.wav")) as w:
        assert w.getnframes() / w.getframerate() > 1.0
    assert json.loads((folder / "summary.json").read_text())["transitions"] == s["transitions"]


def test_visible_is_harvested_without_help():
    s = run_harvest("visible", 0, _config(), options=RunOptions(record=False, echo=False),
                    folder=None)
    attempt = _target_attempt(s, "visible", 0)
    assert attempt["bunch"] in s["harvested"]
    first = s["transitions"][0]
    assert (first["from"], first["trigger"]) == ("head_scan", "cut_point")  # the head saw it
    # (a cane the fingers closed on there may send it to a second look, never to help)
    assert attempt["cut_source"] in ("head", "wrist") and attempt["help_requests"] == 0
    assert "hand_guiding" not in _states(s) and s["joint_limit_violations"] == 0
    assert s["cycle_times_s"][0] <= (20.0 if attempt["cut_source"] == "head" else 30.0)


def test_absent_operator_ends_the_bunch_safely_after_the_patience(tmp_path):
    s = run_harvest("absent", 0, _config(patience=8.0), tmp_path,
                    options=RunOptions(record=False, echo=False))
    assert s["status"] == "completed" and s["bunches_harvested"] == 0
    attempt = s["attempts"][0]
    assert attempt["outcome"] == "failed"
    assert "did not come within 8 s" in attempt["reason"]
    expired = [t for t in s["transitions"] if t["trigger"] == "patience_expired"]
    asked = [t for t in s["transitions"] if t["trigger"] == "asked"]
    assert len(expired) == 1 and expired[0]["time"] - asked[0]["time"] == pytest.approx(8.0,
                                                                                          abs=0.01)
    assert _states(s)[-1] == "done" and s["joint_limit_violations"] == 0


def test_a_failed_cut_looks_again_then_asks_for_help(tmp_path):
    config = HarvestConfig.from_mapping({"harvest": {"max_bunches": 1},
                                         "faults": {"cut_miss": 0.05, "cut_miss_count": 2}})
    s = run_harvest("visible", 0, config, tmp_path, options=RunOptions(record=False,
                                                                        echo=False))
    triggers = [t["trigger"] for t in s["transitions"]]
    first = triggers.index("cut_failed")
    assert triggers[first:first + 2] == ["cut_failed", "arrived"]  # backed off
    # The jaws 5 cm short of the stem close on nothing: raised, they take no weight, and the
    # blades stay open (cutting there would drop the bunch, were it held by a berry).
    missed = s["transitions"][first]
    assert missed["from"] == "check_hold" and "hold no stem" in missed["reason"]
    assert "cut_failed_again" in triggers[first + 2:]
    again = triggers.index("cut_failed_again")  # out of the canopy first, then ask
    assert triggers[again + 1:again + 3] == ["help_needed", "asked"]
    attempt = s["attempts"][0]
    assert attempt["cut_attempts"] == 3 and attempt["cut_source"] == "operator"
    assert attempt["bunch"] in s["harvested"]
    assert s["max_switch_jump_mps"] <= 1e-3  # handed over at rest, its spring relaxed


def test_a_run_that_raises_still_closes_its_bag_and_writes_why(tmp_path, monkeypatch):
    from vendemmia.mission.harvest import Harvest

    step = Harvest.step

    def failing(self):
        if self.ticks == 400:
            raise RuntimeError("a fault in the loop")
        step(self)

    monkeypatch.setattr(Harvest, "step", failing)
    s = run_harvest("visible", 0, _config(), tmp_path,
                    options=RunOptions(record=True, echo=False))
    assert s["status"] == "error" and "a fault in the loop" in s["error"]
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written["status"] == "error" and written["ticks"] == 400
    bag = read_bag(tmp_path / "bag")
    assert bag.counts["/joint_states"] == 80  # every 5th of the 400 ticks
    assert (tmp_path / "fig5.png").exists()


def test_reach_is_judged_by_the_arms_joint_limits():
    from vendemmia.mission import plan
    from vendemmia.mission.harvest import Harvest
    from vendemmia.robot.tool import horizontal_approach

    harvest = Harvest("visible", 0)
    cut = harvest.initial_truth.target_bunch.cut_point
    near = plan.grasp_pose(cut, horizontal_approach(cut, [0.0, 0.0, cut[2]]))
    far = plan.grasp_pose(cut + np.array([0.6, 0.0, 0.0]),
                          horizontal_approach(cut, [0.0, 0.0, cut[2]]))
    assert harvest.reaches("right", near)  # the target hangs on the right
    assert not harvest.reaches("right", far) and not harvest.reaches("left", far)
    harvest.close()



def test_a_bunch_is_given_up_after_its_requests_for_help(tmp_path):
    # An operator who lets go after 1 s of guiding: the tool is left short of the stem, the
    # fingers hold nothing (the blades stay open), and with one request for help allowed the
    # robot backs out of the canopy and gives the bunch up.
    config = HarvestConfig.from_mapping({
        "harvest": {"max_bunches": 1, "max_help_requests": 1, "cut_retries": 0},
        "faults": {"operator_lets_go_after": 1.0}})
    s = run_harvest("occluded", 0, config, tmp_path, options=RunOptions(record=False,
                                                                         echo=False))
    triggers = [t["trigger"] for t in s["transitions"]]
    assert triggers.count("asked") == 1
    again = triggers.index("cut_failed_again")
    assert triggers[again + 1:again + 3] == ["help_needed", "gave_up"]
    attempt = s["attempts"][0]
    assert attempt["help_requests"] == 1 and attempt["outcome"] == "failed"
    assert "after 1 request for help" in attempt["reason"]
    assert s["status"] == "completed" and s["joint_limit_violations"] == 0


def test_the_arm_ends_at_its_observation_pose_carried_with_the_torso():
    # wrist 14: the left arm places its bunch in the container on the right, the torso turned
    # 26° toward it; a goal fixed as the retreat began left the arm in front of the body
    # (18 cm off) once the torso turned back to the row, in the other arm's way.
    from vendemmia.mission.harvest import Harvest

    harvest = Harvest("wrist", 14, _config())
    harvest.run()
    (attempt,) = harvest.attempts
    assert attempt.outcome == "placed"
    here = harvest.tcp_position(attempt.arm)
    assert np.linalg.norm(here - harvest.observation_pose(attempt.arm).position) < 0.05
    harvest.close()


def test_the_world_section_runs_the_harvest_in_the_vineyards_look(tmp_path):
    """``[world] look = "vineyard"``: the row's look and stereo depth, and the target is
    still harvested (on these frames its cut point is often not confident: with help)."""
    from vendemmia.mission.harvest import Harvest

    config = HarvestConfig.from_mapping({"harvest": {"max_bunches": 1},
                                         "world": {"look": "vineyard"}})
    harvest = Harvest("visible", 1, config)
    assert harvest.sim.config.vineyard_look
    assert harvest.sim.config.depth_noise == DepthNoiseModel.stereo()
    harvest.close()
    summary = run_harvest("visible", 1, config, tmp_path,
                          options=RunOptions(record=False, echo=False))
    assert summary["world"] == "vineyard"
    assert "vineyard world" in summary_table(summary).title
    attempt = _target_attempt(summary, "visible", 1)
    assert attempt["outcome"] == "placed"
    assert generate_scene("visible", 1).target in summary["harvested"]
    with pytest.raises(InputError) as info:
        HarvestConfig.from_mapping({"world": {"look": "photo"}})
    assert info.value.field == "world.look"


def test_the_learned_detector_can_run_the_harvest(tmp_path):
    """``[harvest] detector = "learned"``: the mission perceives with the shipped network
    (peduncles found geometrically, as with the classical one) and the target is placed."""
    from vendemmia.mission.harvest import Harvest
    from vendemmia.perception.learned import LearnedDetector

    config = HarvestConfig.from_mapping({"harvest": {"max_bunches": 1, "detector": "learned"}})
    harvest = Harvest("visible", 0, config)
    assert isinstance(harvest.perception.detector, LearnedDetector)
    harvest.close()
    summary = run_harvest("visible", 0, config, tmp_path,
                          options=RunOptions(record=False, echo=False))
    assert summary["detector"] == "learned"
    assert "learned detector" in summary_table(summary).title
    assert _target_attempt(summary, "visible", 0)["outcome"] == "placed"
    with pytest.raises(InputError) as info:
        HarvestConfig.from_mapping({"harvest": {"detector": "neural"}})
    assert info.value.field == "harvest.detector"

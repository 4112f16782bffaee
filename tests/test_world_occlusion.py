"""Occlusion is real: measured from segmentation renders of the target peduncle."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.world.reach import head_look_at, wrist_camera_view
from vendemmia.world.simulation import VineyardSim, peduncle_visibility

W, H = 320, 240


def _head_fraction(sim: VineyardSim) -> float:
    gt = sim.ground_truth()
    center = gt.target_bunch.peduncle.mean(axis=0)
    q = head_look_at(sim.model, sim.data, sim.state().q, center)
    sim.set_joint_positions(q)
    fraction, total = peduncle_visibility(sim, "head_camera", gt.target, W, H)
    assert total > 30  # in view, only (maybe) hidden
    return fraction


def _wrist_fraction(sim: VineyardSim, direction: np.ndarray, distance: float = 0.3) -> float:
    gt = sim.ground_truth()
    center = gt.target_bunch.peduncle.mean(axis=0)
    q0 = sim.state().q
    best = -1.0
    for arm in ("left", "right"):
        q, pos_err, rot_err = wrist_camera_view(sim.model, sim.data, q0, arm,
                                                center + distance * direction, center)
        if pos_err > 0.01 or rot_err > 0.1:
            continue
        sim.set_joint_positions(q)
        fraction, total = peduncle_visibility(sim, f"{arm}_wrist_camera", gt.target, W, H)
        if total > 30:
            best = max(best, fraction)
    sim.set_joint_positions(q0)
    return best


def _views(center: np.ndarray) -> list[np.ndarray]:
    toward = np.array([-center[0], -center[1], 0.0])
    toward /= np.linalg.norm(toward)
    out = []
    for az in (-60.0, -30.0, 0.0, 30.0, 60.0):
        for el in (-20.0, 0.0, 30.0):
            a, e = np.radians(az), np.radians(el)
            rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
            d = np.cos(e) * (rz @ toward) + np.sin(e) * np.array([0.0, 0.0, 1.0])
            out.append(d / np.linalg.norm(d))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_visible_peduncle_is_seen_from_the_head(seed: int) -> None:
    sim = VineyardSim(scenario="visible", seed=seed)
    assert _head_fraction(sim) > 0.6


@pytest.mark.parametrize("seed", [0, 1])
def test_wrist_peduncle_hidden_from_head_seen_from_wrist(seed: int) -> None:
    sim = VineyardSim(scenario="wrist", seed=seed)
    assert _head_fraction(sim) < 0.1
    direction = sim.spec.bunches[sim.spec.target].wrist_view_dir
    assert _wrist_fraction(sim, direction, 0.3) > 0.6


@pytest.mark.parametrize("scenario,seed", [("occluded", 0), ("occluded", 1), ("absent", 0)])
def test_occluded_peduncle_hidden_from_head_and_every_wrist_view(scenario: str,
                                                                   seed: int) -> None:
    sim = VineyardSim(scenario=scenario, seed=seed)
    assert _head_fraction(sim) < 0.1
    center = sim.ground_truth().target_bunch.peduncle.mean(axis=0)
    fractions = [_wrist_fraction(sim, d, 0.3) for d in _views(center)]
    assert max(fractions) >= 0.0  # at least one view was reachable
    assert max(fractions) < 0.1

"""Scene generation: deterministic, varied, physically plausible numbers."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.world.scenario import SCENARIO_NAMES, Scenario, generate_scene


def _flat(spec) -> np.ndarray:
    parts = [np.array([spec.row_x])]
    for b in spec.bunches:
        parts += [b.attach, b.berry_positions.ravel(), b.berry_colors.ravel(), [b.mass]]
    for leaf in spec.leaves:
        parts += [leaf.center, leaf.quat, leaf.radii]
    return np.concatenate([np.ravel(p) for p in parts])


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_same_seed_same_scene_different_seed_different_scene(name: str) -> None:
    a, b, c = generate_scene(name, 7), generate_scene(name, 7), generate_scene(name, 8)
    assert np.array_equal(_flat(a), _flat(b))
    fa, fc = _flat(a), _flat(c)
    assert fa.shape != fc.shape or not np.array_equal(fa, fc)


@pytest.mark.parametrize("name", SCENARIO_NAMES)
@pytest.mark.parametrize("seed", range(4))
def test_scene_numbers_are_plausible(name: str, seed: int) -> None:
    spec = generate_scene(name, seed)
    assert spec.scenario is Scenario(name)
    assert 0 <= spec.target < len(spec.bunches)
    if name == "multi":
        assert 4 <= len(spec.bunches) <= 6
        assert {b.case for b in spec.bunches} >= {"wrist", "occluded"}
    else:
        expected = {"visible": "visible", "wrist": "wrist"}.get(name, "occluded")
        assert spec.bunches[spec.target].case == expected
    for b in spec.bunches:
        assert 0.15 <= b.mass <= 0.6
        assert 1.25 <= b.cut_point[2] <= 1.6
        assert 0.55 <= b.cut_point[0] <= 0.95
        assert 20 <= len(b.berry_radii) <= 60
        assert b.peduncle_length > 0.05
    assert len(spec.leaves) >= 30
    assert spec.operator_present == (name != "absent")
    c = spec.container
    assert np.linalg.norm(c.center - [0.05, -0.19]) < 0.8  # near the right shoulder
    assert 0.6 < c.top_height < 0.9


def test_colours_vary_across_seeds() -> None:
    varieties = {generate_scene("visible", s).bunches[0].variety for s in range(12)}
    assert len(varieties) >= 3


def test_bad_inputs() -> None:
    with pytest.raises(InputError, match="scenario"):
        generate_scene("sunny", 0)
    with pytest.raises(InputError, match="seed"):
        generate_scene("visible", -1)
    with pytest.raises(InputError, match="seed"):
        generate_scene("visible", 1.5)  # type: ignore[arg-type]

"""The D435-like depth noise model: statistics on flat targets match the configured model."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.world.depth_noise import DepthNoiseModel
from vendemmia.world.simulation import VineyardSim


@pytest.mark.parametrize("z", [0.5, 1.0])
def test_flat_target_noise_matches_model(z: float) -> None:
    model = DepthNoiseModel()
    clean = np.full((480, 640), z, dtype=np.float32)
    noisy = model.apply(clean, np.random.default_rng(1))
    valid = noisy > 0
    err = noisy[valid] - z
    expected = model.total_sigma(z)
    assert abs(err.mean()) < 0.1 * expected
    assert err.std() == pytest.approx(expected, rel=0.05)
    assert model.sigma(z) == pytest.approx(z * z * 0.08 / (424 * 0.05))
    # Invalid pixels on a flat target: only the random dropout.
    assert 1.0 - valid.mean() == pytest.approx(model.dropout, abs=0.003)


def test_range_edges_and_thin_structures() -> None:
    model = DepthNoiseModel()
    z = np.full((240, 320), 1.0, dtype=np.float32)
    z[:, :20] = 0.1  # too near
    z[:, -20:] = 3.5  # too far
    z[100:140, 100:200] = 0.6  # a box in front: edges
    z[20:80, 250:252] = 0.7  # a 2-px wide stick: thin
    rng = np.random.default_rng(0)
    out = model.apply(z, rng)
    assert (out[:, :20] == 0).all() and (out[:, -20:] == 0).all()
    interior = out[105:135, 105:195]
    assert (interior > 0).mean() > 0.98
    edge = np.concatenate([out[100, 105:195], out[139, 105:195]])
    assert 0.3 < (edge == 0).mean() < 0.7
    assert (out[20:80, 250:252] == 0).mean() > 0.5


def test_noise_is_seeded() -> None:
    model = DepthNoiseModel()
    z = np.full((60, 80), 0.8, dtype=np.float32)
    a = model.apply(z, np.random.default_rng(3))
    b = model.apply(z, np.random.default_rng(3))
    c = model.apply(z, np.random.default_rng(4))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_rendered_depth_noise_statistics() -> None:
    sim = VineyardSim(scenario="visible", seed=0)
    clean = sim.render("head_camera", 320, 240, noise=False).depth
    model = sim.config.depth_noise
    valid, edge, thin, _ = model.masks(clean)
    errors = []
    for _ in range(4):
        noisy = sim.render("head_camera", 320, 240).depth
        sel = valid & ~edge & ~thin & (noisy > 0) & (clean > 0.3) & (clean < 2.5)
        errors.append((noisy[sel] - clean[sel]) / model.total_sigma(clean[sel]))
    e = np.concatenate(errors)
    assert e.size > 1000
    assert e.std() == pytest.approx(1.0, rel=0.1)


def test_model_validation() -> None:
    with pytest.raises(InputError, match="baseline"):
        DepthNoiseModel(baseline=0.0)
    with pytest.raises(InputError, match="edge_drop"):
        DepthNoiseModel(edge_drop=1.5)
    with pytest.raises(InputError, match="depth"):
        DepthNoiseModel().apply(np.zeros(5), np.random.default_rng(0))
    nan = np.full((6, 8), 0.8, dtype=np.float32)
    nan[2, 3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        DepthNoiseModel().apply(nan, np.random.default_rng(0))
    with pytest.raises(InputError, match="NaN"):
        DepthNoiseModel().masks(nan)


def _reference_masks(model: DepthNoiseModel, depth: np.ndarray, fx: float | None):
    """The masks of the module docstring's steps 1–3, written with whole-image NumPy
    operations: an independent reading of the model to check the compiled pass against."""
    z = depth.astype(np.float32)
    lo, hi = np.float32(model.min_range), np.float32(model.max_range)
    valid = (z >= lo) & (z <= hi)
    k = model.image_thin_width(fx)
    pad = max(1, k)
    zf = np.pad(np.where(valid, z, np.float32(2 * model.max_range)), pad, mode="edge")
    h, w = z.shape

    def shifted(di: int, dj: int) -> np.ndarray:
        return zf[pad + di:pad + di + h, pad + dj:pad + dj + w]

    centre = shifted(0, 0)
    around = np.stack([shifted(-1, 0), shifted(1, 0), shifted(0, -1), shifted(0, 1), centre])
    largest, smallest = around.max(axis=0), around.min(axis=0)
    stride = max(1, k // 6)
    steps = sorted({min(d, k) for d in range(stride, k + stride, stride)})
    west, east, north, south = (np.max([centre, *(shifted(a * d, b * d) for d in steps)],
                                       axis=0)
                                for a, b in ((0, -1), (0, 1), (-1, 0), (1, 0)))
    jump = np.float32(model.edge_jump)
    above = centre * np.float32(1 + model.edge_jump_rel) + jump
    near_side = largest > above
    edge = valid & (near_side | (smallest < centre * np.float32(1 - model.edge_jump_rel) - jump))
    other = np.minimum(np.where(near_side, largest, smallest), hi)
    back = np.maximum(np.minimum(west, east), np.minimum(north, south))
    thin = valid & (k > 0) & (back > above)
    return valid, edge, thin, other


@pytest.mark.parametrize("model", [DepthNoiseModel(), DepthNoiseModel.stereo(),
                                   DepthNoiseModel(thin_width_px=0)])
def test_masks_equal_a_numpy_reading_of_the_model(model: DepthNoiseModel) -> None:
    sim = VineyardSim(scenario="occluded", seed=2)
    frame = sim.render("head_camera", 320, 240, noise=False)
    synthetic = np.random.default_rng(7).uniform(0.1, 3.4, (37, 53)).astype(np.float32)
    synthetic[::5, ::3] = 0.0
    for depth, fx in ((frame.depth, frame.intrinsics.fx), (synthetic, 300.0)):
        got = model.masks(depth, fx=fx)
        expected = _reference_masks(model, depth, fx)
        for name, a, b in zip(("valid", "edge", "thin", "other"), got, expected, strict=True):
            assert np.array_equal(a, b), name
        assert got[1].any() and (model.thin_width_px == 0 or got[2].any())

"""The learned bunch detector: real photos, offline loading, ONNX vs PyTorch, bad inputs."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.perception.learned import LearnedDetector, default_model_path
from vendemmia.perception.learned import postprocess as post
from vendemmia.perception.learned.data import load_coco, split_images
from vendemmia.perception.real_evaluation import evaluate_real, photo_frame
from vendemmia.perception.types import BUNCH

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "wgisd-train"
# The first validation photos of the fixed split (see docs/perception.md).
N_PHOTOS = 4
MIN_F1 = 0.75  # measured 0.786 with the shipped weights (0.725 with the 90-epoch ones)


def _validation_photos():
    if not (REAL / "annotations.json").is_file():
        pytest.skip(f"the real photos are not at {REAL}")
    _, val = split_images(load_coco(REAL))
    return val[:N_PHOTOS]


@pytest.fixture(scope="module")
def detector() -> LearnedDetector:
    return LearnedDetector(threads=1, peduncles=False)


def test_learned_finds_the_annotated_bunches_on_validation_photos(detector):
    photos = _validation_photos()
    f = evaluate_real(REAL, detector, backend="learned", images=photos)
    assert f["images"] == N_PHOTOS and f["true_bunches"] > 20
    assert f["bunch_f1"] >= MIN_F1, f
    # F1 at every threshold: the same as an evaluation at that threshold, and the best no
    # worse than the one at 0.5.
    assert f["f1_by_min_score"]["0.50"] == pytest.approx(f["bunch_f1"])
    best = evaluate_real(REAL, detector, images=photos, min_score=f["best_min_score"])
    assert best["bunch_f1"] == pytest.approx(f["best_f1"]) and f["best_f1"] >= f["bunch_f1"]


def test_classical_backend_fails_the_same_check():
    """The check above tells the backends apart: the colour detector is far below it."""
    from vendemmia.perception.colour_detector import ColourDetector

    photos = _validation_photos()
    f = evaluate_real(REAL, ColourDetector(), backend="classical", images=photos)
    assert (f["bunch_f1"] or 0.0) < MIN_F1


def test_weights_load_and_run_without_a_network(monkeypatch):
    def refuse(*args, **kwargs):
        raise OSError("no network in this test")

    monkeypatch.setattr(socket, "socket", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    path = default_model_path()
    assert path.is_file() and path.stat().st_size <= 30e6
    meta = json.loads(path.with_suffix(".json").read_text())
    assert {"calibration", "seed", "commit", "validation_images"} <= set(meta)
    det = LearnedDetector(threads=1)
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    out = det.detect(photo_frame(rgb))
    assert all(d.kind == BUNCH and d.mask.shape == (480, 640) for d in out)
    assert all(0.0 <= d.score <= 1.0 for d in out)


def test_onnx_detections_equal_the_torch_models():
    torch = pytest.importorskip("torch")
    from vendemmia.perception.learned.network import BunchNet
    from vendemmia.perception.learned.train import STATE_NAME

    path = default_model_path()
    net = BunchNet()
    net.load_state_dict(torch.load(path.with_name(STATE_NAME), map_location="cpu",
                                   weights_only=True))
    net.eval()

    def torch_forward(x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return net(torch.from_numpy(x)).numpy()

    onnx_det = LearnedDetector(threads=1, peduncles=False)
    torch_det = LearnedDetector(threads=1, peduncles=False, forward=torch_forward)
    photos = _validation_photos()[:2]
    from vendemmia.perception.learned.data import read_rgb
    from vendemmia.perception.learned.detector import input_size, preprocess

    for im in photos:
        rgb = read_rgb(im.path)
        x = preprocess(rgb, input_size(*rgb.shape[:2], onnx_det.input_width))
        assert np.abs(onnx_det.forward(x) - torch_forward(x)).max() < 1e-3
        a, b = onnx_det.bunches(rgb), torch_det.bunches(rgb)
        assert len(a) == len(b) > 0
        for da, db in zip(a, b, strict=True):
            iou = (da.mask & db.mask).sum() / (da.mask | db.mask).sum()
            assert iou > 0.98 and abs(da.score - db.score) < 1e-3


def test_touching_bunches_with_two_cores_are_two_instances():
    yy, xx = np.mgrid[0:100, 0:160]
    a = (xx - 55) ** 2 + (yy - 50) ** 2 < 30**2
    b = (xx - 105) ** 2 + (yy - 50) ** 2 < 30**2
    p_fg = np.where(a | b, 0.95, 0.02).astype(np.float32)
    core = ((xx - 55) ** 2 + (yy - 50) ** 2 < 12**2) | ((xx - 105) ** 2 + (yy - 50) ** 2
                                                           < 12**2)
    p_core = np.where(core, 0.9, 0.05).astype(np.float32)
    labels, n = post.instances(p_fg, p_core)
    assert n == 2
    assert set(np.unique(labels[a & ~b])) == {labels[50, 55]}
    assert labels[50, 55] != labels[50, 105]
    feats = post.instance_features(labels, n, p_fg, p_core)
    assert feats.shape == (2, 4) and np.allclose(feats[:, 0], np.log(0.95 / 0.05), atol=0.3)


def test_platt_fit_orders_scores():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, (400, 4))
    y = rng.uniform(0, 1, 400) < x[:, 0]
    calib = post.fit_platt(x, y)
    s = calib(np.array([[0.05, 0.5, 0.5, 0.5], [0.95, 0.5, 0.5, 0.5]]))
    assert s[0] < 0.3 < 0.7 < s[1]


def test_bad_inputs_name_the_field(detector, tmp_path):
    from vendemmia.perception.detector import make_detector
    from vendemmia.perception.learned.train import TrainConfig

    cases = [
        (lambda: detector.detect("not a frame"), "frame"),
        (lambda: detector.bunches(np.zeros((4, 4), np.uint8)), "rgb"),
        (lambda: detector.bunches(np.zeros((64, 64, 3), np.float32)), "rgb"),
        (lambda: evaluate_real(tmp_path, detector), "real"),
        (lambda: evaluate_real(REAL, detector, min_score=2.0), "min_score"),
        (lambda: TrainConfig(epochs=0), "epochs"),
        (lambda: TrainConfig(threads=0), "threads"),
        (lambda: TrainConfig(crop=100), "crop"),
        (lambda: TrainConfig(ema_decay=1.0), "ema_decay"),
        (lambda: make_detector("mask-rcnn"), "backend"),
        (lambda: make_detector("learned", threads=0), "threads"),
        (lambda: make_detector("learned", threads=1.5), "threads"),
    ]
    for call, field in cases:
        with pytest.raises(InputError) as err:
            call()
        assert err.value.field == field

"""Training targets, the fixed split and the real-photo evaluation's command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vendemmia.perception.learned import data as D  # noqa: N812
from vendemmia.perception.real_evaluation import average_precision, box_iou, greedy_match

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "wgisd-train"


def test_box_only_bunch_is_supervised_by_ellipses(tmp_path):
    im = D.CocoImage(tmp_path / "x.jpg", np.array([[20.0, 10.0, 60.0, 90.0]]), ((),), False)
    rgb = np.zeros((100, 100, 3), np.uint8)
    fg, core = D.coco_targets(im, rgb, 1.0)
    assert fg[50, 40] == 1 and core[50, 40] == 1          # the box's centre
    assert fg[12, 22] == D.IGNORE and core[12, 22] == D.IGNORE  # a corner of the box
    assert fg[50, 90] == 0 and core[50, 90] == 0          # outside every box
    assert core[20, 40] == D.IGNORE and fg[20, 40] == D.IGNORE  # beyond the inner ellipses


def test_touching_masks_get_separate_cores():
    yy, xx = np.mgrid[0:80, 0:120]
    a = (xx - 40) ** 2 + (yy - 40) ** 2 < 25**2
    b = (xx - 85) ** 2 + (yy - 40) ** 2 < 25**2
    fg, core = D.targets_from_masks([a, b & ~a], a.shape)
    assert fg[a | b].all()
    from scipy import ndimage

    _, n = ndimage.label(core)
    assert n == 2


def test_a_bunch_of_separate_berries_has_one_core():
    mask = np.zeros((120, 120), bool)
    yy, xx = np.mgrid[0:120, 0:120]
    for cy in range(30, 95, 12):
        for cx in range(35, 90, 12):
            mask |= (xx - cx) ** 2 + (yy - cy) ** 2 < 5**2
    from scipy import ndimage

    _, n = ndimage.label(D.core_of(mask))
    assert n == 1


def test_split_is_fixed_by_file_name_hash(tmp_path):
    ims = [D.CocoImage(tmp_path / f"img_{i}.jpg", np.zeros((0, 4)), (), False)
           for i in range(20)]
    train, val = D.split_images(ims)
    _, val2 = D.split_images(list(reversed(ims)))
    assert len(val) == 4 and len(train) == 16
    assert {i.name for i in val} == {i.name for i in val2}


def test_three_way_split_is_disjoint_and_fixed(tmp_path):
    ims = [D.CocoImage(tmp_path / f"img_{i}.jpg", np.zeros((0, 4)), (), False)
           for i in range(84)]
    split = D.fixed_split(ims)
    names = {k: {i.name for i in v} for k, v in split.items()}
    assert [len(names[k]) for k in ("train", "calibration", "validation")] == [59, 8, 17]
    assert not (names["train"] & names["calibration"]) and not (names["train"]
                                                                 & names["validation"])
    assert not names["calibration"] & names["validation"]
    again = D.fixed_split(list(reversed(ims)))
    assert all({i.name for i in again[k]} == names[k] for k in names)
    # The validation photos are those of the two-way split, unchanged.
    assert names["validation"] == {i.name for i in D.split_images(ims)[1]}


def test_matching_and_ap():
    truth = np.array([[0, 0, 10, 10], [20, 20, 30, 30]], float)
    dets = np.array([[0, 0, 10, 9], [21, 20, 30, 30], [50, 50, 60, 60]], float)
    scores = np.array([0.9, 0.8, 0.95])
    hits = greedy_match(box_iou(dets, truth), scores)
    assert hits.tolist() == [True, True, False]
    ap = average_precision(scores, hits, 2)
    assert 0.5 < ap < 0.8  # the top-scored detection is wrong
    assert average_precision(np.array([0.9, 0.8]), np.array([True, True]), 2) == 1.0


class _TruthAndDecoys:
    """A detector that returns each photo's true boxes scored 0.8 and, beside them, as many
    boxes that match nothing scored 0.3: F1 is known at every threshold."""

    def __init__(self, photos):
        self.boxes = {im.name: im.boxes for im in photos}

    def detect(self, frame):
        from vendemmia.perception.types import BUNCH, Detection

        h, w = frame.rgb.shape[:2]
        out = []
        for x0, y0, x1, y1 in self.boxes[frame.name]:
            for score, (u0, v0, u1, v1) in ((0.8, (x0, y0, x1 - 1, y1 - 1)),
                                            (0.3, (w - 3, h - 3, w - 1, h - 1))):
                mask = np.zeros((h, w), bool)
                mask[int(v0): int(v1) + 1, int(u0): int(u1) + 1] = True
                out.append(Detection(BUNCH, mask, score, (int(u0), int(v0), int(u1), int(v1))))
        return out


def test_f1_at_every_threshold_and_the_best():
    if not (REAL / "annotations.json").is_file():
        pytest.skip(f"the real photos are not at {REAL}")
    from vendemmia.perception.real_evaluation import evaluate_real

    photos = D.load_coco(REAL)[:2]
    f = evaluate_real(REAL, _TruthAndDecoys(photos), images=photos)
    # Up to 0.30 every true box is found among twice as many detections: P 0.5, R 1, F1 2/3;
    # from 0.35 to 0.80 only the true ones: F1 1; above 0.80 none.
    for key, value in f["f1_by_min_score"].items():
        expected = 2 / 3 if float(key) <= 0.3 else 1.0 if float(key) <= 0.8 else 0.0
        assert value == pytest.approx(expected), key
    assert f["best_min_score"] == 0.35 and f["best_f1"] == pytest.approx(1.0)
    assert f["bunch_f1"] == pytest.approx(1.0)  # at the default 0.5


def test_eval_real_command_writes_the_keys(tmp_path):
    if not (REAL / "annotations.json").is_file():
        pytest.skip(f"the real photos are not at {REAL}")
    from vendemmia.cli import main

    out = tmp_path / "real.json"
    assert main(["eval", "perception", "--real", str(REAL), "--split", "validation",
                 "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    for key in ("images", "bunch_precision", "bunch_recall", "bunch_f1", "ap50",
                "false_confident_rate", "ms_per_image", "backend"):
        assert key in figures
    assert figures["images"] == 17 and figures["backend"] == "learned"

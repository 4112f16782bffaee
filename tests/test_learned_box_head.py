"""The box head: its targets, decoding and loss, the crops' boxes, the instances from boxes."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.perception.learned import box_head as bh
from vendemmia.perception.learned import postprocess as post
from vendemmia.perception.learned.augment import augment
from vendemmia.perception.learned.data import IGNORE, Sample, mask_boxes

BOXES = np.array([[10.0, 20.0, 70.0, 100.0], [60.0, 30.0, 122.0, 90.0], [200.0, 200.0, 203.0,
                                                                          204.0]])


def test_targets_peak_at_each_centre_and_regress_the_sides():
    heat, sides, weight, heat_mask = bh.box_targets(BOXES, (64, 64))
    assert heat.shape == weight.shape == heat_mask.shape == (64, 64)
    assert sides.shape == (4, 64, 64)
    # One peak (exactly 1) per box, in the cell holding its centre.
    peaks = np.argwhere(heat >= 0.999)
    centres = {(int((y0 + y1) / 2 // 4), int((x0 + x1) / 2 // 4)) for x0, y0, x1, y1 in BOXES}
    assert {tuple(p) for p in peaks} == centres
    # Each box's regression weights sum to 1; the sides point at the box's edges.
    assert np.isclose(weight.sum(), 3.0, atol=1e-4)
    i, j = 15, 10  # the first box's centre cell: (40, 60) px
    assert weight[i, j] > 0
    x = 4 * (j + 0.5)
    y = 4 * (i + 0.5)
    assert np.allclose(4 * sides[:, i, j], [x - 10, y - 20, 70 - x, 100 - y])
    # Cells of no box carry no regression.
    assert weight[50:, :40].sum() == 0


def test_decoding_the_targets_gives_back_the_boxes():
    heat, sides, weight, _ = bh.box_targets(BOXES, (64, 64))
    boxes, scores, _ = bh.decode(heat, np.where(weight > 0, sides, 1.0))
    order = np.argsort(boxes[:, 0])
    assert np.allclose(boxes[order], BOXES, atol=1e-4)
    assert np.allclose(scores, 1.0)


def test_ignored_boxes_and_padding_are_left_out_of_the_heatmap_loss():
    valid = np.ones((16, 16), bool)
    valid[:, 12:] = False
    heat, _, weight, heat_mask = bh.box_targets(BOXES[:1], (16, 16),
                                                ignored=np.array([[0.0, 0.0, 8.0, 8.0]]),
                                                valid=valid)
    assert heat_mask[:2, :2].sum() == 0 and heat_mask[:, 12:].sum() == 0
    assert heat_mask[10, 8] == 1 and heat[15, 10] == 1.0 and weight[:, 12:].sum() == 0


def test_nms_keeps_the_best_of_overlapping_boxes():
    boxes = np.array([[0, 0, 10, 10], [1, 0, 11, 10], [20, 20, 30, 30]], float)
    keep = bh.nms(boxes, np.array([0.5, 0.9, 0.4]))
    assert list(keep) == [1, 2]


def test_crop_boxes_follow_scale_crop_and_flip():
    rgb = np.zeros((100, 100, 3), np.uint8)
    fg = np.zeros((100, 100), np.uint8)
    fg[20:60, 30:50] = 1
    boxes = mask_boxes([fg > 0])
    assert np.allclose(boxes, [[30, 20, 50, 60]])
    sample = Sample(rgb, fg, fg.copy(), "rendered", boxes)
    for seed in range(6):
        crop = augment(sample, np.random.default_rng(seed), 64)
        got = np.vstack([crop.boxes, crop.ignored])
        assert len(got) <= 1
        if len(crop.boxes):
            # The box is the bounds of the crop's foreground (nearest-resized: ±1 px).
            rows = np.flatnonzero((crop.foreground == 1).any(axis=1))
            cols = np.flatnonzero((crop.foreground == 1).any(axis=0))
            x0, y0, x1, y1 = crop.boxes[0]
            assert abs(x0 - cols[0]) <= 1.5 and abs(x1 - cols[-1] - 1) <= 1.5
            assert abs(y0 - rows[0]) <= 1.5 and abs(y1 - rows[-1] - 1) <= 1.5
        assert (crop.foreground[~crop.valid] == IGNORE).all()


def test_box_instances_are_disjoint_masks_inside_their_boxes():
    p_fg = np.full((60, 100), 0.05, np.float32)
    p_fg[10:50, 10:90] = 0.95  # one foreground blob over two touching boxes
    boxes = np.array([[10.0, 10.0, 50.0, 50.0], [50.0, 10.0, 90.0, 50.0],
                      [0.0, 52.0, 20.0, 60.0]])
    labels, feats = post.box_instances(boxes, np.array([0.9, 0.8, 0.3]), p_fg)
    assert feats.shape == (3, len(post.BOX_FEATURES))
    assert set(np.unique(labels[10:50, 10:50])) == {1}
    assert set(np.unique(labels[10:50, 50:90])) == {2}
    # The third box has no foreground: its inner ellipse, and a fill of 0.
    third = labels == 3
    assert third.any() and third[:52].sum() == 0 and feats[2, 2] == 0.0
    assert np.allclose(feats[:2, 2], 1.0) and feats[0, 0] > feats[1, 0] > feats[2, 0]


def test_box_loss_is_zero_for_exact_sides_and_lower_for_a_right_heatmap():
    torch = pytest.importorskip("torch")
    from vendemmia.perception.learned.train import _box_loss

    heat, sides, weight, heat_mask = (torch.from_numpy(a)[None] for a in
                                      bh.box_targets(BOXES[:2], (32, 32)))
    logit_right = torch.logit(heat.clamp(1e-3, 1 - 1e-3))
    logit_flat = torch.full_like(heat, -2.0)
    exact = torch.log(sides.clamp(min=1e-3))
    for logit in (logit_right, logit_flat):
        out = torch.cat([logit[:, None], exact], dim=1)
        _, giou = _box_loss(out, heat, sides, weight, heat_mask)
        assert float(giou) < 1e-5
    right, _ = _box_loss(torch.cat([logit_right[:, None], exact], dim=1), heat, sides,
                         weight, heat_mask)
    flat, _ = _box_loss(torch.cat([logit_flat[:, None], exact], dim=1), heat, sides, weight,
                        heat_mask)
    assert float(right) < 0.5 * float(flat)
    # Sides half as long: a GIoU loss near 1 - 1/4 (the box a quarter of the area).
    _, half = _box_loss(torch.cat([logit_right[:, None], exact - np.log(2.0)], dim=1), heat,
                        sides, weight, heat_mask)
    assert 0.6 < float(half) < 0.8

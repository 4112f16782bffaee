"""Copy-paste: bunches of other photos pasted into a photo's crop, with their labels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from vendemmia.perception.learned import data as D  # noqa: N812
from vendemmia.perception.learned.augment import augment

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "wgisd-train"


def _red_bunch(size: int = 30) -> D.Cutout:
    yy, xx = np.mgrid[0:size, 0:size]
    mask = (xx - size / 2 + 0.5) ** 2 + (yy - size / 2 + 0.5) ** 2 < (size / 2) ** 2
    rgb = np.zeros((size, size, 3), np.uint8)
    rgb[...] = (230, 20, 20)
    return D.Cutout(rgb, mask)


def _grey_photo(source: str) -> D.Sample:
    rgb = np.full((256, 256, 3), 120, np.uint8)
    zeros = np.zeros((256, 256), np.uint8)
    return D.Sample(rgb, zeros, zeros.copy(), source, np.zeros((0, 4)))


def test_pasted_bunches_are_labelled_where_they_are_drawn():
    pasted_crops = 0
    for seed in range(24):
        crop = augment(_grey_photo("real"), np.random.default_rng(seed), 128, 256,
                       [_red_bunch()])
        on = crop.foreground == 1
        _, n = ndimage.label(on)
        if n == 0:
            assert len(crop.boxes) == 0
            continue
        pasted_crops += 1
        rgb = crop.rgb.astype(int)
        redness = rgb[..., 0] - rgb[..., 1]
        assert redness[on].mean() > 120          # the pasted pixels are the bunch's
        assert abs(redness[~on & crop.valid].mean()) < 15  # the rest is the photo
        # Every pasted pixel lies in a pasted bunch's box (pastes may overlap, merging
        # their pixels; one hidden by a later paste is among the unsupervised boxes).
        boxed = np.zeros_like(on)
        for x0, y0, x1, y1 in np.vstack([crop.boxes, crop.ignored]).round().astype(int):
            boxed[y0:y1, x0:x1] = True
        assert boxed[on].all()
        assert len(crop.boxes) + len(crop.ignored) >= n
        for x0, y0, x1, y1 in crop.boxes.round().astype(int):  # and every box is on one
            assert on[y0:y1, x0:x1].mean() > 0.5
        assert (crop.core[~on] != 1).all()      # cores lie inside the pasted masks
    assert 4 <= pasted_crops <= 20               # about half the crops (probability 0.5)


def test_renders_and_crops_without_cutouts_get_nothing_pasted():
    for seed in range(8):
        rng = np.random.default_rng(seed)
        assert not (augment(_grey_photo("rendered"), rng, 128, 256, [_red_bunch()])
                    .foreground == 1).any()
        assert not (augment(_grey_photo("real"), rng, 128, 256).foreground == 1).any()


def test_a_bunch_hidden_by_a_paste_leaves_the_supervised_boxes():
    photo = _grey_photo("real")
    fg = np.zeros((256, 256), np.uint8)
    fg[100:110, 100:110] = 1  # a 10 px bunch, smaller than any paste at this scale
    photo = D.Sample(photo.rgb, fg, fg.copy(), "real", np.array([[100.0, 100, 110, 110]]))
    hidden = 0
    for seed in range(40):
        crop = augment(photo, np.random.default_rng(seed), 256, 256, [_red_bunch(60)])
        for x0, y0, x1, y1 in crop.boxes.round().astype(int):
            assert (crop.foreground[y0:y1, x0:x1] == 1).any()
        small = [b for b in np.vstack([crop.boxes, crop.ignored])
                 if (b[2] - b[0]) * (b[3] - b[1]) < 200]
        if small and any(np.allclose(b, small[0]) for b in crop.ignored):
            hidden += 1
            x0, y0, x1, y1 = small[0].round().astype(int)
            assert (crop.foreground[y0:y1, x0:x1] == 1).mean() > 0.6
    assert hidden >= 1


@pytest.mark.skipif(not REAL.is_dir(), reason="the shared WGISD folder is not here")
def test_cutouts_are_the_masked_bunches_of_the_photos():
    images = [im for im in D.load_coco(REAL) if im.has_masks][:2]
    cutouts = D.bunch_cutouts(images)
    masked = sum(1 for im in images for p in im.polygons if p)
    assert 0 < len(cutouts) <= masked
    for c in cutouts:
        assert c.rgb.shape[:2] == c.mask.shape and c.mask.sum() >= 400
        # cut to the mask's bounds: every edge row and column touches the bunch
        assert c.mask[0].any() and c.mask[-1].any()
        assert c.mask[:, 0].any() and c.mask[:, -1].any()

"""Random crops and photometric jitter of training samples (NumPy/OpenCV, seeded).

Geometry: a random rescale around the scale the detector sees the source at (photos: their
longest side at the network's input width; renders: 640 × 480 scaled to it), a random
``crop`` × ``crop`` window (padded with ignored pixels when the image is smaller) and a
horizontal flip; the boxes follow, clipped to the window (a box with less than
:data:`MIN_VISIBLE` of its area in the window is returned apart, as not to be supervised).
Copy-paste (after Ghiasi et al., "Simple Copy-Paste is a Strong Data Augmentation Method for
Instance Segmentation", CVPR 2021): with probability :data:`PASTE_PROBABILITY` a photo's crop
gets one to three annotated bunches of other photos (:class:`~.data.Cutout`) pasted at its
scale (× 0.85–1.15), their edges blended over a pixel; a bunch they hide for more than
:data:`MAX_HIDDEN` of its box leaves the supervised boxes.
Colour: hue, saturation, brightness and contrast jitter, blur and noise;
rendered images get stronger jitter (domain randomisation), so that the network does not
learn the renderer's exact colours.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from vendemmia.perception.learned.data import IGNORE, Cutout, Sample, core_of

MIN_VISIBLE = 0.4
PASTE_PROBABILITY = 0.5
MAX_HIDDEN = 0.6
PASTE_SPREAD = 0.15  # log-scale half range around the crop's scale
RENDER_WIDTH = 640  # the simulated cameras' frames
SCALE_SPREAD = 0.35  # log-scale half range


def _jitter(rgb: NDArray[np.uint8], rng: np.random.Generator, strong: bool
            ) -> NDArray[np.uint8]:
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).astype(np.float32)
    hue = 10.0 if strong else 4.0
    hsv[..., 0] = (hsv[..., 0] + rng.uniform(-hue, hue)) % 180.0
    hsv[..., 1] *= rng.uniform(0.6, 1.4) if strong else rng.uniform(0.8, 1.2)
    hsv[..., 2] *= rng.uniform(0.6, 1.4) if strong else rng.uniform(0.75, 1.25)
    out = cv2.cvtColor(np.clip(hsv, 0, 255).astype(np.uint8), cv2.COLOR_HSV2RGB)
    x = out.astype(np.float32)
    contrast = rng.uniform(0.7, 1.3)
    x = (x - x.mean()) * contrast + x.mean()
    if strong:
        x += rng.uniform(-12.0, 12.0, size=3)  # colour cast
    if rng.random() < 0.3:
        k = int(rng.choice([3, 5]))
        x = cv2.GaussianBlur(x, (k, k), 0)
    sigma = rng.uniform(0.0, 8.0 if strong else 4.0)
    if sigma > 0.5:
        x += rng.normal(0.0, sigma, size=x.shape).astype(np.float32)
    return np.clip(x, 0, 255).astype(np.uint8)


@dataclass
class Crop:
    """One augmented training crop.

    Attributes:
        rgb: (crop, crop, 3) uint8; ``foreground``, ``core``: (crop, crop) uint8 targets.
        boxes: (N, 4) bunch boxes in the crop's px (x0, y0, x1, y1; x1, y1 exclusive).
        ignored: (M, 4) boxes mostly outside the crop (not supervised).
        valid: (crop, crop) bool, the pixels on the image (False: padding).
    """

    rgb: NDArray[np.uint8]
    foreground: NDArray[np.uint8]
    core: NDArray[np.uint8]
    boxes: NDArray[np.float64]
    ignored: NDArray[np.float64]
    valid: NDArray[np.bool_]


def _crop_boxes(boxes: NDArray[np.float64], scale: float, c0: int, r0: int, cw: int, ch: int
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    b = np.asarray(boxes, float).reshape(-1, 4) * scale - np.array([c0, r0, c0, r0])
    area = np.maximum((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1]), 1e-9)
    clipped = b.copy()
    clipped[:, [0, 2]] = np.clip(b[:, [0, 2]], 0, cw)
    clipped[:, [1, 3]] = np.clip(b[:, [1, 3]], 0, ch)
    seen = (clipped[:, 2] - clipped[:, 0]) * (clipped[:, 3] - clipped[:, 1])
    frac = np.where((clipped[:, 2] > clipped[:, 0]) & (clipped[:, 3] > clipped[:, 1]),
                    seen / area, 0.0)
    keep = frac >= MIN_VISIBLE
    return clipped[keep], clipped[(frac > 0) & ~keep]


def _mirror(boxes: NDArray[np.float64], width: int) -> NDArray[np.float64]:
    """Boxes (N, 4) (x0, y0, x1, y1) of an image ``width`` px wide, flipped left-right."""
    return np.column_stack([width - boxes[:, 2], boxes[:, 1], width - boxes[:, 0],
                            boxes[:, 3]]).reshape(-1, 4)


def _paste(out: Crop, cutout: Cutout, scale: float, rng: np.random.Generator) -> Crop:
    """``out`` with ``cutout`` resized by ``scale`` pasted at a random place within its valid
    pixels (``out`` itself if the bunch does not fit)."""
    h, w = cutout.mask.shape
    nh, nw = round(h * scale), round(w * scale)
    rows = np.flatnonzero(out.valid.any(axis=1))
    cols = np.flatnonzero(out.valid.any(axis=0))
    if nh < 4 or nw < 4 or nh > rows.size or nw > cols.size:
        return out
    rgb = cv2.resize(cutout.rgb, (nw, nh), interpolation=cv2.INTER_AREA if scale < 1
                     else cv2.INTER_LINEAR)
    mask = cv2.resize(cutout.mask.astype(np.uint8), (nw, nh),
                      interpolation=cv2.INTER_NEAREST).astype(bool)
    r0 = int(rng.integers(0, rows.size - nh + 1))
    c0 = int(rng.integers(0, cols.size - nw + 1))
    window = np.s_[r0:r0 + nh, c0:c0 + nw]
    alpha = cv2.GaussianBlur(mask.astype(np.float32), (3, 3), 0)[..., None]
    image = out.rgb.copy()
    image[window] = np.round(alpha * rgb + (1.0 - alpha) * image[window]).astype(np.uint8)
    foreground, core = out.foreground.copy(), out.core.copy()
    foreground[window][mask] = 1
    core[window][mask] = 0
    core[window][core_of(mask)] = 1
    pasted = np.zeros(out.valid.shape, dtype=bool)
    pasted[window] = mask
    boxes, ignored = [], [out.ignored]
    for box in out.boxes:
        x0, y0, x1, y1 = (int(np.floor(box[0])), int(np.floor(box[1])),
                          int(np.ceil(box[2])), int(np.ceil(box[3])))
        area = max((x1 - x0) * (y1 - y0), 1)
        hidden = pasted[y0:y1, x0:x1].sum() / area
        (ignored if hidden > MAX_HIDDEN else boxes).append(box.reshape(1, 4))
    ys, xs = np.nonzero(mask)
    boxes.append(np.array([[c0 + xs.min(), r0 + ys.min(), c0 + xs.max() + 1,
                            r0 + ys.max() + 1]], dtype=float))
    return Crop(image, foreground, core, np.concatenate(boxes),
                np.concatenate(ignored).reshape(-1, 4), out.valid)


def augment(sample: Sample, rng: np.random.Generator, crop: int = 256,
            input_width: int = 512, cutouts: Sequence[Cutout] = ()) -> Crop:
    """One random crop of ``sample`` (see module docstring) around the scale the detector
    sees it at with a network input ``input_width`` px wide; a photo's crop may get bunches
    of ``cutouts`` pasted in (none if empty)."""
    h, w = sample.rgb.shape[:2]
    base = input_width / max(h, w) if sample.source == "real" else input_width / RENDER_WIDTH
    scale = base * float(np.exp(rng.uniform(-SCALE_SPREAD, SCALE_SPREAD)))
    nh, nw = max(round(h * scale), 8), max(round(w * scale), 8)
    rgb = cv2.resize(sample.rgb, (nw, nh), interpolation=cv2.INTER_AREA if scale < 1
                     else cv2.INTER_LINEAR)
    fg = cv2.resize(sample.foreground, (nw, nh), interpolation=cv2.INTER_NEAREST)
    core = cv2.resize(sample.core, (nw, nh), interpolation=cv2.INTER_NEAREST)
    out_rgb = np.zeros((crop, crop, 3), dtype=np.uint8)
    out_fg = np.full((crop, crop), IGNORE, dtype=np.uint8)
    out_core = np.full((crop, crop), IGNORE, dtype=np.uint8)
    r0 = int(rng.integers(0, max(nh - crop, 0) + 1))
    c0 = int(rng.integers(0, max(nw - crop, 0) + 1))
    ch, cw = min(crop, nh), min(crop, nw)
    out_rgb[:ch, :cw] = rgb[r0: r0 + ch, c0: c0 + cw]
    out_fg[:ch, :cw] = fg[r0: r0 + ch, c0: c0 + cw]
    out_core[:ch, :cw] = core[r0: r0 + ch, c0: c0 + cw]
    valid = np.zeros((crop, crop), dtype=bool)
    valid[:ch, :cw] = True
    boxes, ignored = _crop_boxes(sample.boxes, scale, c0, r0, cw, ch)
    out = Crop(out_rgb, out_fg, out_core, boxes, ignored, valid)
    if cutouts and sample.source == "real" and rng.random() < PASTE_PROBABILITY:
        for _ in range(int(rng.integers(1, 4))):
            cutout = cutouts[int(rng.integers(len(cutouts)))]
            factor = float(np.exp(rng.uniform(-PASTE_SPREAD, PASTE_SPREAD)))
            out = _paste(out, cutout, scale * factor, rng)
    if rng.random() < 0.5:
        out = Crop(out.rgb[:, ::-1], out.foreground[:, ::-1], out.core[:, ::-1],
                   _mirror(out.boxes, crop), _mirror(out.ignored, crop), out.valid[:, ::-1])
    return Crop(_jitter(np.ascontiguousarray(out.rgb), rng, sample.source != "real"),
                np.ascontiguousarray(out.foreground), np.ascontiguousarray(out.core),
                out.boxes, out.ignored, np.ascontiguousarray(out.valid))

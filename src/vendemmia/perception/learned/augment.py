"""Random crops and photometric jitter of training samples (NumPy/OpenCV, seeded).

Geometry: a random rescale around the scale the detector sees the source at (photos: their
longest side at the network's input width; renders: 640 × 480 scaled to it), a random
``crop`` × ``crop`` window (padded with ignored pixels when the image is smaller) and a
horizontal flip; the boxes follow, clipped to the window (a box with less than
:data:`MIN_VISIBLE` of its area in the window is returned apart, as not to be supervised).
Colour: hue, saturation, brightness and contrast jitter, blur and noise;
rendered images get stronger jitter (domain randomisation), so that the network does not
learn the renderer's exact colours.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from vendemmia.perception.learned.data import IGNORE, Sample

MIN_VISIBLE = 0.4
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


def augment(sample: Sample, rng: np.random.Generator, crop: int = 256,
            input_width: int = 512) -> Crop:
    """One random crop of ``sample`` (see module docstring) around the scale the detector
    sees it at with a network input ``input_width`` px wide."""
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
    if rng.random() < 0.5:
        out_rgb, out_fg, out_core = out_rgb[:, ::-1], out_fg[:, ::-1], out_core[:, ::-1]
        valid = valid[:, ::-1]
        boxes, ignored = _mirror(boxes, crop), _mirror(ignored, crop)
    out_rgb = _jitter(np.ascontiguousarray(out_rgb), rng, sample.source != "real")
    return Crop(out_rgb, np.ascontiguousarray(out_fg), np.ascontiguousarray(out_core),
                boxes, ignored, np.ascontiguousarray(valid))

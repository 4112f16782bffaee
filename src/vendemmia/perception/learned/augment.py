"""Random crops and photometric jitter of training samples (NumPy/OpenCV, seeded).

Geometry: a random rescale around the scale the detector sees the source at (photos: their
longest side at :data:`PHOTO_SIDE` px; renders: 640 × 480 at :data:`RENDER_SCALE`), a random
``crop`` × ``crop`` window (padded with ignored pixels when the image is smaller) and a
horizontal flip. Colour: hue, saturation, brightness and contrast jitter, blur and noise;
rendered images get stronger jitter (domain randomisation), so that the network does not
learn the renderer's exact colours.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from vendemmia.perception.learned.data import IGNORE, Sample

PHOTO_SIDE = 384
RENDER_SCALE = 0.6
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


def augment(sample: Sample, rng: np.random.Generator, crop: int = 256
            ) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8]]:
    """One random (crop, crop, 3) RGB crop and its two (crop, crop) target maps."""
    h, w = sample.rgb.shape[:2]
    base = PHOTO_SIDE / max(h, w) if sample.source == "real" else RENDER_SCALE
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
    if rng.random() < 0.5:
        out_rgb, out_fg, out_core = out_rgb[:, ::-1], out_fg[:, ::-1], out_core[:, ::-1]
    out_rgb = _jitter(np.ascontiguousarray(out_rgb), rng, sample.source != "real")
    return out_rgb, np.ascontiguousarray(out_fg), np.ascontiguousarray(out_core)

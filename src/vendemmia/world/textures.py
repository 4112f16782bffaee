"""Procedural textures of the vineyard (leaf veins, soil and dry grass, distant foliage) and
a PNG encoder for MuJoCo's in-memory texture assets.

Every texture is an (H, W, 3) uint8 array drawn from the caller's Generator; the tiled ones
(ground, foliage) wrap around seamlessly. Row 0 is the texture's top, i.e. its v = 1 in
MuJoCo's texture coordinates.
"""

from __future__ import annotations

import math
import struct
import zlib

import numpy as np
from numpy.typing import NDArray

Image = NDArray[np.uint8]

# The leaf's vein pattern (palmate, five main veins) in the leaf's plane: the angles (rad,
# from the leaf's +y, the midrib) of the main veins; the lobes of canopy.leaf_outline point
# the same way.
LEAF_VEINS = (0.0, -0.9, 0.9, -1.85, 1.85)


def png_bytes(image: Image) -> bytes:
    """``image`` (H, W, 3) uint8 as a PNG file (8-bit RGB, no interlace)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    h, w = img.shape[:2]
    raw = np.concatenate([np.zeros((h, 1), dtype=np.uint8), img.reshape(h, w * 3)], axis=1)

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)) + chunk(b"IEND", b""))


def tileable_noise(rng: np.random.Generator, size: int, cells: int) -> NDArray[np.float64]:
    """(size, size) value noise in [0, 1], ``cells`` random values per side, bilinearly
    interpolated and wrapping around."""
    grid = rng.random((cells, cells))
    x = np.arange(size) * cells / size
    i0 = np.floor(x).astype(int)
    f = x - i0
    f = f * f * (3.0 - 2.0 * f)  # smoothstep
    i1 = (i0 + 1) % cells
    rows = grid[i0] * (1.0 - f)[:, None] + grid[i1] * f[:, None]
    return rows[:, i0] * (1.0 - f)[None, :] + rows[:, i1] * f[None, :]


def _octaves(rng: np.random.Generator, size: int, cells: tuple[int, ...]) -> NDArray[np.float64]:
    total = np.zeros((size, size))
    weight = 0.0
    for k, c in enumerate(cells):
        a = 0.55**k
        total += a * tileable_noise(rng, size, c)
        weight += a
    return total / weight


def leaf_texture(rng: np.random.Generator, size: int = 128) -> Image:
    """A grapevine leaf's veins: light main and secondary veins on a mid-grey blade with a
    little mottling, to be coloured by the leaf's face colour (MuJoCo multiplies them). The
    leaf's petiole junction is the texture's centre, its midrib points up (v → 1)."""
    v, u = np.mgrid[0:size, 0:size]
    x = (u + 0.5) / size * 2.0 - 1.0
    y = 1.0 - (v + 0.5) / size * 2.0
    r = np.hypot(x, y)
    ang = np.arctan2(x, y)  # from +y
    blade = 0.80 + 0.06 * (_octaves(rng, size, (8, 16, 32)) - 0.5)
    vein = np.zeros((size, size))
    for a0 in LEAF_VEINS:
        d = np.abs(((ang - a0 + math.pi) % (2 * math.pi)) - math.pi) * np.maximum(r, 1e-3)
        width = 0.028 * (1.0 - 0.7 * np.clip(r, 0.0, 1.0))
        vein = np.maximum(vein, np.clip(1.0 - d / width, 0.0, 1.0) * (r < 0.95))
        # Secondary veins: from points along the main vein, 40° outward on both sides.
        for s in np.arange(0.15, 0.9, 0.13):
            px, py = s * math.sin(a0), s * math.cos(a0)
            for side in (-1.0, 1.0):
                b = a0 + side * 0.75
                dx, dy = math.sin(b), math.cos(b)
                t = (x - px) * dx + (y - py) * dy
                dist = np.abs((x - px) * dy - (y - py) * dx)
                on = (t > 0.0) & (t < 0.35 * (1.0 - s))
                vein = np.maximum(vein, np.clip(1.0 - dist / 0.012, 0.0, 1.0) * on * 0.7)
    value = np.clip(blade + 0.22 * vein, 0.0, 1.0)
    tint = np.stack([value * 0.98, value, value * 0.94], axis=-1)
    return (255.0 * np.clip(tint, 0.0, 1.0) + 0.5).astype(np.uint8)


def ground_texture(rng: np.random.Generator, size: int = 512, grass: float = 0.5) -> Image:
    """Soil with dry grass, tiling: brown soil of several noise octaves with pebbles and clods,
    tufts of straw-coloured (and a few greyish-green) blades; ``grass`` ∈ [0, 1] is how much
    of the soil the tufts cover."""
    soil_hue = np.array([0.45, 0.36, 0.26]) * rng.uniform(0.85, 1.1)
    shade = _octaves(rng, size, (3, 6, 12, 24, 48, 96))
    img = soil_hue[None, None, :] * (0.7 + 0.8 * (shade[..., None] - 0.5))
    # Pebbles and clods.
    n = int(size * size / 400)
    pu, pv = rng.integers(0, size, (2, n))
    tone = rng.uniform(0.75, 1.3, n)
    for du in (0, 1):
        for dv in (0, 1):
            img[(pv + dv) % size, (pu + du) % size] *= tone[:, None]
    # Dry grass: short strokes, clustered where a coarse noise is high.
    clump = _octaves(rng, size, (5, 10))
    clump = np.clip((clump - 0.5) * 2.5 + 0.5, 0.0, 1.0)
    blades = int(size * size * 0.02 * (0.3 + grass))
    bu, bv = rng.random((2, blades)) * size
    keep = rng.random(blades) < clump[bv.astype(int) % size, bu.astype(int) % size] ** 1.5
    bu, bv = bu[keep], bv[keep]
    ang = rng.uniform(0.0, math.pi, len(bu))
    length = rng.uniform(6.0, 18.0, len(bu))
    straw = np.array([0.74, 0.66, 0.44])
    colour = straw[None] * rng.uniform(0.75, 1.15, (len(bu), 1))
    greenish = rng.random(len(bu)) < 0.2
    colour[greenish] = np.array([0.50, 0.52, 0.32]) * rng.uniform(0.8, 1.1, (greenish.sum(), 1))
    for s in np.linspace(0.0, 1.0, 14):
        cu = (bu + s * length * np.cos(ang)).astype(int) % size
        cv = (bv + s * length * np.sin(ang)).astype(int) % size
        img[cv, cu] = colour
    return (255.0 * np.clip(img, 0.0, 1.0) + 0.5).astype(np.uint8)


def foliage_texture(rng: np.random.Generator, size: int = 128) -> Image:
    """A distant canopy, tiling: greens of several octaves with dark gaps between leaves."""
    n = _octaves(rng, size, (8, 16, 32))
    fine = tileable_noise(rng, size, 48)
    base = np.array([0.30, 0.50, 0.18]) * rng.uniform(0.9, 1.1)
    value = 0.55 + 0.7 * (n - 0.5) + 0.25 * (fine - 0.5)
    value = np.where(fine < 0.18, value * 0.45, value)  # gaps
    img = base[None, None, :] * value[..., None]
    img[..., 0] += 0.05 * (n - 0.5)
    return (255.0 * np.clip(img, 0.0, 1.0) + 0.5).astype(np.uint8)

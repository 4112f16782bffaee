"""The scene's look, randomised from the seed: bunches, canopy, trunks, the next row, ground,
sky and the camera's exposure.

Drawn from a generator of its own (``scenario_rng`` under another name), *after* the scene's
physics: the same (scenario, seed) gives the same bunches, leaves, canes, posts and the same
harvest mechanics as a scene without this look, bit for bit; only what is drawn changes. The
extra leaves keep out of the lines of sight the scene generator keeps clear (the scenario's
visibility cases stand).

Domain randomisation (per seed): variety colours and their tints, berry counts and sizes
(:mod:`~vendemmia.world.bunch_shape`), 80–140 extra leaves and their colours, trunk spacing
and thickness, the soil's hue and the grass cover, the sky (clear, hazy or overcast), and the
camera's exposure (a gain of 0.85–1.15 and a white balance within ±4 % per channel).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from vendemmia.validation import FloatArray
from vendemmia.world.bunch_shape import BunchLook, make_bunch_look
from vendemmia.world.canopy import RowLook
from vendemmia.world.scenario import (
    CORDON_HEIGHT,
    UPPER_WIRE_HEIGHT,
    BunchSpec,
    _ClearZones,
    _leaf_color,
    _leaf_rotation,
    _quat_from_matrix,
)

NEXT_ROW_DISTANCE = 2.5  # m behind this row (a common table-grape row spacing)
ROW_HALF_LENGTH = 4.5  # m of row drawn either side of the robot
EXPOSURE_GAIN = (0.85, 1.15)


@dataclass(frozen=True)
class SceneLook:
    """What the scene looks like beyond its physics (see module docstring).

    Attributes:
        bunches: one :class:`BunchLook` per bunch of the scene.
        row: the extra leaves, trunks and the next row.
        ground_seed: seed of the ground's texture.
        grass: share of the soil covered by dry grass, [0, 1].
        sky_top, sky_bottom: (3,) RGB of the sky's gradient.
        exposure: (3,) per-channel gain of the camera (exposure × white balance).
    """

    bunches: tuple[BunchLook, ...]
    row: RowLook
    ground_seed: int
    grass: float
    sky_top: FloatArray
    sky_bottom: FloatArray
    exposure: FloatArray


def look_rng(scenario: str, seed: int) -> np.random.Generator:
    """The look's own Generator of a (scenario, seed) pair."""
    digest = hashlib.sha256(f"vendemmia-look:{scenario}:{int(seed)}".encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def _sky(rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    kind = rng.choice(3, p=[0.55, 0.3, 0.15])
    if kind == 0:  # clear
        top = np.array([0.36, 0.55, 0.86]) * rng.uniform(0.85, 1.05)
        bottom = np.array([0.78, 0.84, 0.92]) * rng.uniform(0.9, 1.05)
    elif kind == 1:  # hazy
        top = np.array([0.55, 0.66, 0.82]) * rng.uniform(0.9, 1.05)
        bottom = np.array([0.86, 0.87, 0.86]) * rng.uniform(0.9, 1.05)
    else:  # overcast
        grey = rng.uniform(0.62, 0.8)
        top = np.array([grey, grey, grey * 1.04])
        bottom = np.array([grey, grey, grey]) * 1.12
    return np.clip(top, 0.0, 1.0), np.clip(bottom, 0.0, 1.0)


def _row(rng: np.random.Generator, row_x: float, bunches: tuple[BunchSpec, ...],
         clear: _ClearZones) -> RowLook:
    centres, quats, radii, colours = [], [], [], []
    target = int(rng.integers(80, 141))
    tries = 0
    while len(centres) < target and tries < 4000:
        tries += 1
        if rng.random() < 0.6:  # behind and above the fruit zone, along the whole row
            y = rng.uniform(-ROW_HALF_LENGTH, ROW_HALF_LENGTH)
            x = row_x + rng.uniform(-0.02, 0.3)
            z = float(UPPER_WIRE_HEIGHT + 0.1 - abs(rng.normal(0.0, 0.35)))
        else:  # the neighbouring vines' canopy, beyond the scene's own
            side = 1.0 if rng.random() < 0.5 else -1.0
            y = side * rng.uniform(1.1, ROW_HALF_LENGTH)
            x = row_x + rng.uniform(-0.22, 0.15)
            z = float(UPPER_WIRE_HEIGHT - abs(rng.normal(0.0, 0.3)))
        if z < 1.25:
            continue
        centre = np.array([x, y, z])
        size = float(rng.uniform(0.06, 0.1))
        if clear.blocked(centre, size):
            continue
        normal = np.array([-1.0, 0.0, 0.0]) + rng.normal(0.0, 0.5, 3)
        normal[2] += 0.4 if z > 1.8 else 0.0
        rot = _leaf_rotation(normal, float(rng.uniform(0.0, 2 * math.pi)))
        centres.append(centre)
        quats.append(_quat_from_matrix(rot))
        radii.append(np.array([size, size * rng.uniform(0.85, 1.0), 0.0025]))
        colours.append(_leaf_color(rng))
    # Trunks every 1–1.3 m, none within 0.15 m of a bunch (laterally); the cordon beyond the
    # colliding one (|y| > 1.8 m).
    wood = np.clip(np.array([0.30, 0.22, 0.14]) * rng.uniform(0.8, 1.15), 0.05, 0.9)
    trunks: list[tuple[FloatArray, FloatArray, float]] = []
    y = -ROW_HALF_LENGTH + rng.uniform(0.0, 0.6)
    while y < ROW_HALF_LENGTH:
        if min(abs(y - b.attach[1]) for b in bunches) > 0.15:
            r = float(rng.uniform(0.028, 0.045))
            base = np.array([row_x + rng.normal(0.0, 0.02), y, 0.0])
            mid = np.array([row_x + rng.normal(0.0, 0.03), y + rng.normal(0.0, 0.04), 0.9])
            top = np.array([row_x, y + rng.normal(0.0, 0.05), CORDON_HEIGHT + 0.02])
            trunks += [(base, mid, r), (mid, top, r * 0.9)]
        y += float(rng.uniform(1.0, 1.3))
    for side in (-1.0, 1.0):
        start = np.array([row_x, side * 1.8, CORDON_HEIGHT + 0.02])
        end = np.array([row_x, side * ROW_HALF_LENGTH, CORDON_HEIGHT + 0.02])
        trunks.append((start, end, 0.022))
    # The next row: foliage blobs and posts, 2.5 m behind.
    ys = np.arange(-8.0, 8.01, 0.8) + rng.uniform(-0.3, 0.3)
    far = np.column_stack([np.full(len(ys), row_x + NEXT_ROW_DISTANCE) + rng.normal(0, 0.08,
                                                                                  len(ys)),
                           ys, 1.4 + rng.normal(0.0, 0.08, len(ys))])
    far_sizes = np.column_stack([rng.uniform(0.3, 0.45, len(ys)), rng.uniform(0.55, 0.75, len(ys)),
                                 rng.uniform(0.5, 0.7, len(ys))])
    far_posts = np.column_stack([np.full(5, row_x + NEXT_ROW_DISTANCE + 0.05),
                                 np.arange(-8.0, 8.01, 4.0) + rng.uniform(-0.3, 0.3)])
    return RowLook(np.array(centres).reshape(-1, 3), np.array(quats).reshape(-1, 4),
                   np.array(radii).reshape(-1, 3), np.array(colours).reshape(-1, 3),
                   tuple(trunks), far, far_sizes, far_posts, wood)


def make_scene_look(rng: np.random.Generator, row_x: float, bunches: tuple[BunchSpec, ...],
                    clear: _ClearZones) -> SceneLook:
    """The look of a scene whose row is at ``row_x`` (m) with ``bunches``; ``clear`` holds
    the lines of sight the scene keeps clear."""
    looks = tuple(
        make_bunch_look(rng, b.mass, b.berry_positions, b.berry_radii, b.rachis_length,
                        b.variety, b.peduncle_color)
        for b in bunches
    )
    row = _row(rng, row_x, bunches, clear)
    top, bottom = _sky(rng)
    gain = rng.uniform(*EXPOSURE_GAIN)
    balance = 1.0 + rng.uniform(-0.04, 0.04, 3)
    return SceneLook(
        bunches=looks,
        row=row,
        ground_seed=int(rng.integers(0, 2**31 - 1)),
        grass=float(rng.uniform(0.2, 0.9)),
        sky_top=top,
        sky_bottom=bottom,
        exposure=gain * balance,
    )

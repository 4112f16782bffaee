"""The vine row's look beyond the fruit: lobed leaves, the canopy behind and above the fruit
zone, neighbouring vines, trunks, the next row.

Leaves: a grapevine leaf's outline is palmate, five lobes along the veins of
:data:`~vendemmia.world.textures.LEAF_VEINS` with serrated edges and a petiolar sinus, the
blade slightly cupped; in the leaf's frame (its z the blade's normal, its y the midrib) the
outline spans the :class:`~vendemmia.world.scenario.LeafSpec`'s semi-axes. A leaf is two
one-sided surfaces 0.8 mm apart, the upper face dark and glossy, the lower one paler (both
faces' colours: a leaf seen from behind shows the pale one), both carrying the vein texture.
Leaves placed to hide a peduncle (role ``occluder``) have shallow sinuses and lobes so that
they cover at least 92 % of the radius the generator gave them in every direction.

Everything here is visual (MuJoCo contype = conaffinity = 0): foliage gives way to an arm,
and the trunks, the extended cordon and wires and the next row stand where the arms never
reach (adding contacts there would change the harvest's mechanics); the row's posts, wires,
canes and cordon that collide are the scene generator's, unchanged.

Frames: world frame (z up, the robot at the origin facing +x, the row along y), metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vendemmia.geometry import quat_to_matrix
from vendemmia.validation import FloatArray
from vendemmia.world.meshes import IntArray
from vendemmia.world.textures import LEAF_VEINS

OUTLINE_POINTS = 36
LEAF_GAP = 0.0008  # m between the two faces
LEAF_TONES = 4  # colour groups of the leaves (one mesh per group and face)


def leaf_outline(lobe_depth: float, sinus_depth: float, serration: float,
                 points: int = OUTLINE_POINTS) -> tuple[FloatArray, FloatArray]:
    """Angles (from +y, rad) and radii (max 1) of a palmate outline with five lobes."""
    theta = np.linspace(-math.pi, math.pi, points, endpoint=False)
    lobes = np.zeros(points)
    for k, a in enumerate(LEAF_VEINS):
        d = ((theta - a + math.pi) % (2 * math.pi)) - math.pi
        lobes = np.maximum(lobes, (1.0 - 0.12 * (k >= 3)) * np.exp(-(d / 0.42) ** 2))
    r = 1.0 - lobe_depth * (1.0 - lobes)
    back = np.abs(np.abs(theta) - math.pi)
    r *= 1.0 - sinus_depth * np.exp(-(back / 0.28) ** 2)
    r *= 1.0 - serration * np.abs(np.sin(theta * points / 4.0))
    return theta, r / r.max()


@dataclass(frozen=True)
class LeafMeshes:
    """All leaves as meshes: per tone, the upper faces and the lower faces (world frame)."""

    upper: tuple[tuple[FloatArray, IntArray, FloatArray], ...]  # (vertices, faces, uv)
    lower: tuple[tuple[FloatArray, IntArray, FloatArray], ...]
    upper_colours: FloatArray  # (tones, 3)
    lower_colours: FloatArray


def _leaf_faces(points: int) -> IntArray:
    k = np.arange(points)
    return np.column_stack([np.zeros(points, dtype=int), 1 + k,
                            1 + (k + 1) % points]).astype(np.int32)


def leaf_meshes(rng: np.random.Generator, centres: FloatArray, quats: FloatArray,
                radii: FloatArray, colours: FloatArray, occluder: np.ndarray) -> LeafMeshes:
    """Meshes of the leaves (``centres`` (L, 3) m, ``quats`` (L, 4) w x y z with the blade's
    normal along local z, ``radii`` (L, 3) semi-axes m, ``colours`` (L, 3) RGB, ``occluder``
    (L,) bool), grouped into :data:`LEAF_TONES` colour tones by brightness."""
    n = len(centres)
    brightness = np.asarray(colours).sum(axis=1)
    edges = np.quantile(brightness, np.linspace(0, 1, LEAF_TONES + 1)[1:-1]) if n else []
    tone = np.searchsorted(edges, brightness) if n else np.zeros(0, dtype=int)
    faces1 = _leaf_faces(OUTLINE_POINTS)
    per_tone: list[tuple[list, list, list]] = [([], [], []) for _ in range(LEAF_TONES)]
    for i in range(n):
        if occluder[i]:
            theta, r = leaf_outline(0.06, 0.05, 0.015)
            r = r / r.min() * 0.92  # at least 92 % of the given radius everywhere
        else:
            theta, r = leaf_outline(rng.uniform(0.15, 0.3), rng.uniform(0.25, 0.45), 0.03)
            r = r * rng.uniform(0.95, 1.05)
        x = np.concatenate([[0.0], r * np.sin(theta)])
        y = np.concatenate([[0.0], r * np.cos(theta)])
        rr = np.hypot(x, y)
        cup = rng.uniform(0.06, 0.16)
        wave = 0.03 * np.sin(3.0 * np.arctan2(x, y) + rng.uniform(0, 2 * math.pi)) * rr
        z = (cup * rr * rr + wave) * radii[i, 0]
        local = np.column_stack([x * radii[i, 0], y * radii[i, 1], z])
        rot = quat_to_matrix(np.asarray(quats[i], dtype=float))
        world = local @ rot.T + centres[i]
        below = (local - np.array([0.0, 0.0, LEAF_GAP])) @ rot.T + centres[i]
        uv = np.column_stack([0.5 + 0.5 * x / 1.02, 0.5 + 0.5 * y / 1.02])
        bucket = per_tone[int(tone[i])]
        bucket[0].append(world)
        bucket[1].append(below)
        bucket[2].append(uv)
    upper, lower = [], []
    up_col, low_col = [], []
    for t, (ws, bs, uvs) in enumerate(per_tone):
        sel = tone == t
        base = (np.asarray(colours)[sel].mean(axis=0) if sel.any()
                else np.array([0.2, 0.45, 0.12]))
        up_col.append(np.clip(base * 0.95, 0.02, 0.9))
        low_col.append(np.clip(base * 0.8 + np.array([0.12, 0.14, 0.10]), 0.02, 0.9))
        m = len(ws)
        offs = (np.arange(m, dtype=np.int32) * (OUTLINE_POINTS + 1))[:, None, None]
        f = (faces1[None] + offs).reshape(-1, 3) if m else np.zeros((0, 3), dtype=np.int32)
        v_up = np.concatenate(ws) if m else np.zeros((0, 3))
        v_low = np.concatenate(bs) if m else np.zeros((0, 3))
        uv_all = np.concatenate(uvs) if m else np.zeros((0, 2))
        upper.append((v_up, f, uv_all))
        lower.append((v_low, f[:, ::-1].copy(), uv_all))
    return LeafMeshes(tuple(upper), tuple(lower), np.array(up_col), np.array(low_col))


@dataclass(frozen=True)
class RowLook:
    """The visual-only parts of the row (world frame, m).

    Attributes:
        leaves: (L, 3) centres, (L, 4) quats, (L, 3) radii, (L, 3) colours of the extra
            canopy leaves (behind and above the fruit zone, neighbouring vines).
        trunks: (start, end, radius) capsules of the trunks and the cordon beyond the
            colliding one.
        far_row: (K, 3) centres and (K, 3) semi-axes of the next row's foliage blobs.
        far_posts: (P, 2) x, y of the next row's posts.
        wood: (3,) RGB of the trunks.
    """

    leaf_centres: FloatArray
    leaf_quats: FloatArray
    leaf_radii: FloatArray
    leaf_colours: FloatArray
    trunks: tuple[tuple[FloatArray, FloatArray, float], ...]
    far_row: FloatArray
    far_sizes: FloatArray
    far_posts: FloatArray
    wood: FloatArray

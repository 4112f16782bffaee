"""Small triangle meshes for the scene's visual geometry, and MuJoCo's binary mesh format.

Every function returns vertices (V, 3) float and faces (F, 3) int, faces wound
counter-clockwise seen from outside (MuJoCo's convention: the outward normal by the right-hand
rule). Units are those of the inputs (m in the scene).

:func:`msh_bytes` encodes a mesh in MuJoCo's ``.msh`` binary format (four int32 counts, then
float32 vertices, normals, texture coordinates and int32 faces), which the model compiler
reads from an in-memory asset without parsing text.
"""

from __future__ import annotations

import math
import struct
from functools import cache

import numpy as np
from numpy.typing import NDArray

from vendemmia.validation import FloatArray

IntArray = NDArray[np.int32]


@cache
def unit_icosphere(subdivisions: int = 1) -> tuple[FloatArray, IntArray]:
    """An icosphere of radius 1: 12 vertices and 20 faces, ×4 faces per subdivision
    (42 vertices and 80 faces at 1). Read-only arrays (cached)."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
             (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9),
             (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6),
             (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    points = [np.array(v, dtype=float) / np.linalg.norm(v) for v in verts]
    for _ in range(subdivisions):
        midpoint: dict[tuple[int, int], int] = {}
        new = []
        for a, b, c in faces:
            ab, bc, ca = (_midpoint(points, midpoint, p, q) for p, q in ((a, b), (b, c), (c, a)))
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    v = np.array(points)
    f = np.array(faces, dtype=np.int32)
    v.flags.writeable = False
    f.flags.writeable = False
    return v, f


def _midpoint(points: list[FloatArray], known: dict[tuple[int, int], int], a: int, b: int
              ) -> int:
    """Index of the unit vector halfway between ``points[a]`` and ``points[b]`` (added once)."""
    key = (min(a, b), max(a, b))
    if key not in known:
        p = points[a] + points[b]
        points.append(p / np.linalg.norm(p))
        known[key] = len(points) - 1
    return known[key]


def frame_from_axis(axis: FloatArray) -> FloatArray:
    """(..., 3, 3) rotations whose third column is the unit vector ``axis`` (..., 3)."""
    z = np.asarray(axis, dtype=float)
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    helper = np.zeros_like(z)
    helper[..., 0] = 1.0
    near_x = np.abs(z[..., 0]) > 0.9
    helper[near_x] = (0.0, 1.0, 0.0)
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def ellipsoids(centres: FloatArray, axes: FloatArray, semi: FloatArray,
               subdivisions: int = 1) -> tuple[FloatArray, IntArray]:
    """Many ellipsoids as one mesh: ``centres`` (N, 3), unit long-axis directions ``axes``
    (N, 3), semi-axes ``semi`` (N, 2) = (equatorial, polar)."""
    unit, faces = unit_icosphere(subdivisions)
    c = np.asarray(centres, dtype=float)
    s = np.asarray(semi, dtype=float)
    rot = frame_from_axis(axes)  # (N, 3, 3)
    scaled = unit[None, :, :] * np.stack([s[:, 0], s[:, 0], s[:, 1]], axis=-1)[:, None, :]
    verts = np.einsum("nij,nvj->nvi", rot, scaled) + c[:, None, :]
    offsets = (np.arange(len(c), dtype=np.int32) * len(unit))[:, None, None]
    return verts.reshape(-1, 3), (faces[None, :, :] + offsets).reshape(-1, 3).astype(np.int32)


def tubes(starts: FloatArray, ends: FloatArray, radii: FloatArray, sides: int = 4,
          caps: bool = False) -> tuple[FloatArray, IntArray]:
    """Prisms of ``sides`` sides from ``starts`` (N, 3) to ``ends`` (N, 3), radii (N,) (a
    stem, a pedicel, a branch): 2·sides vertices and 2·sides faces each, + 2·sides − 4 with
    ``caps`` (open ends are for stalks that end inside a berry or a branch)."""
    a = np.asarray(starts, dtype=float)
    b = np.asarray(ends, dtype=float)
    r = np.asarray(radii, dtype=float)
    d = b - a
    length = np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where(length > 1e-9, d / np.maximum(length, 1e-9), np.array([0.0, 0.0, 1.0]))
    rot = frame_from_axis(d)
    ang = 2.0 * math.pi * np.arange(sides) / sides
    ring = np.stack([np.cos(ang), np.sin(ang), np.zeros(sides)], axis=-1)  # (S, 3)
    ring_w = np.einsum("nij,sj->nsi", rot, ring) * r[:, None, None]
    verts = np.concatenate([a[:, None, :] + ring_w, b[:, None, :] + ring_w], axis=1)
    faces = []
    for k in range(sides):
        k2 = (k + 1) % sides
        faces += [(k, k2, sides + k2), (k, sides + k2, sides + k)]
    for k in range(1, sides - 1) if caps else ():  # caps, as fans
        faces += [(0, k + 1, k), (sides, sides + k, sides + k + 1)]
    f = np.array(faces, dtype=np.int32)
    offsets = (np.arange(len(a), dtype=np.int32) * 2 * sides)[:, None, None]
    return verts.reshape(-1, 3), (f[None] + offsets).reshape(-1, 3).astype(np.int32)


def merge(parts: list[tuple[FloatArray, IntArray]]) -> tuple[FloatArray, IntArray]:
    """One mesh of several (vertex indices shifted)."""
    verts, faces, n = [], [], 0
    for v, f in parts:
        verts.append(np.asarray(v, dtype=float).reshape(-1, 3))
        faces.append(np.asarray(f, dtype=np.int32).reshape(-1, 3) + n)
        n += len(verts[-1])
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32)
    return np.concatenate(verts), np.concatenate(faces)


def msh_bytes(vertices: FloatArray, faces: IntArray, texcoords: FloatArray | None = None
              ) -> bytes:
    """The mesh in MuJoCo's binary ``.msh`` format (no normals: MuJoCo computes smooth
    ones; ``texcoords`` (V, 2) optional, one per vertex)."""
    v = np.ascontiguousarray(vertices, dtype="<f4")
    f = np.ascontiguousarray(faces, dtype="<i4")
    t = (np.zeros((0, 2), dtype="<f4") if texcoords is None
         else np.ascontiguousarray(texcoords, dtype="<f4"))
    header = struct.pack("<4i", len(v), 0, len(t), len(f))
    return header + v.tobytes() + t.tobytes() + f.tobytes()

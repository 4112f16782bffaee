"""Rotations, poses and segments: the only place where quaternion conventions are decided.

Quaternions are unit quaternions in MuJoCo's order **(w, x, y, z)** everywhere in vendemmia.
Rotation matrices map frame coordinates to world coordinates. These helpers are written for
single rotations in control-loop hot paths (plain NumPy, no SciPy objects; the orientation
error of the control tick is compiled with Numba). The distance from a point to a segment
is here too: :func:`point_segment_distance` for one point, :func:`closest_points_on_segments`
for many points against many segments at once (the same projection, clamped to the segment).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.validation import FloatArray


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """a × b for two 3-vectors (``np.cross`` costs tens of µs per call; this costs ~1)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def skew(v: FloatArray) -> FloatArray:
    """The 3×3 matrix [v]× such that [v]× w = v × w."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@nb.njit(cache=True, nogil=True)
def rotation_error_into(desired: FloatArray, current: FloatArray, out: FloatArray) -> None:
    """Write the rotation vector of ``R_d · Rᵀ`` (rad, world frame) into ``out`` (3,).

    The paper's orientation error o_d ∗ o⁻¹ (Eq. 16): the rotation that takes the current
    orientation R onto the desired one R_d. ``desired`` is R_d flattened row-major (9,), as in
    :attr:`vendemmia.types.EndEffectorTarget.packed`; ``current`` is R (3×3). Compiled, for
    the control tick (one 3×3 scratch array).
    """
    r = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            r[i, j] = (
                desired[3 * i] * current[j, 0]
                + desired[3 * i + 1] * current[j, 1]
                + desired[3 * i + 2] * current[j, 2]
            )
    _log_into(r, out)


@nb.njit(cache=True, nogil=True)
def _log_into(rotation: FloatArray, out: FloatArray) -> None:
    cos_angle = 0.5 * (rotation[0, 0] + rotation[1, 1] + rotation[2, 2] - 1.0)
    cos_angle = min(1.0, max(-1.0, cos_angle))
    v0 = rotation[2, 1] - rotation[1, 2]
    v1 = rotation[0, 2] - rotation[2, 0]
    v2 = rotation[1, 0] - rotation[0, 1]
    angle = math.acos(cos_angle)
    if angle < 1e-6:
        scale = 0.5
    elif math.pi - angle > 1e-4:
        scale = 0.5 * angle / math.sin(angle)
    else:
        # Near π: the axis comes from the symmetric part, its sign from the skew part.
        best = 0
        best_value = -math.inf
        for k in range(3):
            value = rotation[k, k] - cos_angle
            if value > best_value:
                best, best_value = k, value
        a = np.empty(3)
        for i in range(3):
            a[i] = 0.5 * (rotation[i, best] + rotation[best, i])
        a[best] -= cos_angle
        norm = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        sign = 1.0 if a[0] * v0 + a[1] * v1 + a[2] * v2 >= 0.0 else -1.0
        for i in range(3):
            out[i] = sign * angle * a[i] / norm
        return
    out[0] = scale * v0
    out[1] = scale * v1
    out[2] = scale * v2


def rotation_log(rotation: FloatArray) -> FloatArray:
    """Rotation vector (axis · angle, rad) of a rotation matrix, angle in [0, π].

    For the paper's orientation error o_d ∗ o⁻¹ (Eq. 16) pass R_d Rᵀ: the result is the
    world-frame rotation vector that takes the current orientation onto the desired one.
    """
    out = np.empty(3)
    _log_into(np.ascontiguousarray(rotation, dtype=np.float64), out)
    return out


def rotation_exp(rotation_vector: FloatArray) -> FloatArray:
    """Rotation matrix of a rotation vector (axis · angle, rad): Rodrigues' formula."""
    angle = float(np.linalg.norm(rotation_vector))
    if angle < 1e-12:
        return np.eye(3) + skew(rotation_vector)
    k = skew(rotation_vector / angle)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def quat_to_matrix_entries(w: float, x: float, y: float, z: float) -> tuple[float, ...]:
    """The nine entries, row-major, of the rotation matrix of the quaternion (w, x, y, z),
    normalised first; plain floats (arithmetic on NumPy scalars costs about four times as
    much, and the trajectory's samples need it 500 times a second)."""
    s = 2.0 / (w * w + x * x + y * y + z * z)
    return (
        1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y),
        s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x),
        s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y),
    )


def quat_to_matrix(quaternion: ArrayLike) -> FloatArray:
    """Rotation matrix of a quaternion (w, x, y, z), normalised first."""
    w, x, y, z = np.asarray(quaternion, dtype=float).tolist()
    return np.array(quat_to_matrix_entries(w, x, y, z)).reshape(3, 3)


def matrix_to_quat(rotation: FloatArray) -> FloatArray:
    """Unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix (Shepperd's method)."""
    m = rotation
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                      (m[1, 0] - m[0, 1]) / s])
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = np.array([(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s,
                      (m[0, 2] + m[2, 0]) / s])
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = np.array([(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s,
                      (m[1, 2] + m[2, 1]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = np.array([(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s,
                      (m[1, 2] + m[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return -q if q[0] < 0.0 else q


def yaw_rotation(yaw: float) -> FloatArray:
    """Rotation by ``yaw`` (rad) about the world z axis."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def look_at_rotation(forward: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> FloatArray:
    """A rotation whose +x axis is ``forward`` and whose +z axis is as close to ``up`` as can be."""
    x = np.asarray(forward, dtype=float)
    x = x / np.linalg.norm(x)
    up_vector = np.asarray(up, dtype=float)
    y = np.cross(up_vector, x)
    if np.linalg.norm(y) < 1e-9:
        y = np.cross(np.array([0.0, 1.0, 0.0]) if abs(x[1]) < 0.9 else np.array([1.0, 0, 0]), x)
    y = y / np.linalg.norm(y)
    z = np.cross(x, y)
    return np.column_stack([x, y, z])


def point_segment_distance(point: FloatArray, start: FloatArray, end: FloatArray) -> float:
    """Distance from ``point`` to the segment from ``start`` to ``end`` (3-vectors in one
    frame; in their unit): to the point's projection on the segment's line, clamped to the
    segment (a segment shorter than 1e-6 counts as its start)."""
    ab = end - start
    t = float(np.clip((point - start) @ ab / max(ab @ ab, 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(point - (start + t * ab)))


def closest_points_on_segments(points: FloatArray, starts: FloatArray,
                               ends: FloatArray) -> FloatArray:
    """(N, S, 3) the point of each segment nearest each point: ``points`` (N, 3) projected on
    the segments from ``starts`` (S, 3) to ``ends`` (S, 3), clamped to them (one frame; the
    segments must have a length)."""
    ab = ends - starts
    rel = points[:, None, :] - starts[None]
    s = np.clip((rel * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0.0, 1.0)
    return starts[None] + s[..., None] * ab[None]

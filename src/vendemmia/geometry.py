"""Rotations and poses: the only place where quaternion conventions are decided.

Quaternions are unit quaternions in MuJoCo's order **(w, x, y, z)** everywhere in vendemmia.
Rotation matrices map frame coordinates to world coordinates. These helpers are written for
single rotations in control-loop hot paths (plain NumPy, no SciPy objects).
"""

from __future__ import annotations

import math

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


def rotation_log(rotation: FloatArray) -> FloatArray:
    """Rotation vector (axis · angle, rad) of a rotation matrix, angle in [0, π].

    For the paper's orientation error o_d ∗ o⁻¹ (Eq. 16) pass R_d Rᵀ: the result is the
    world-frame rotation vector that takes the current orientation onto the desired one.
    """
    cos_angle = 0.5 * (rotation[0, 0] + rotation[1, 1] + rotation[2, 2] - 1.0)
    cos_angle = min(1.0, max(-1.0, cos_angle))
    vee = np.array(
        [
            rotation[2, 1] - rotation[1, 2],
            rotation[0, 2] - rotation[2, 0],
            rotation[1, 0] - rotation[0, 1],
        ]
    )
    angle = math.acos(cos_angle)
    if angle < 1e-6:
        return 0.5 * vee
    if math.pi - angle > 1e-4:
        return (0.5 * angle / math.sin(angle)) * vee
    # Near π: the axis comes from the symmetric part, its sign from the skew part.
    symmetric = 0.5 * (rotation + rotation.T) - cos_angle * np.eye(3)
    k = int(np.argmax(np.diag(symmetric)))
    axis = symmetric[:, k] / np.linalg.norm(symmetric[:, k])
    if axis @ vee < 0.0:
        axis = -axis
    return angle * axis


def rotation_exp(rotation_vector: FloatArray) -> FloatArray:
    """Rotation matrix of a rotation vector (axis · angle, rad): Rodrigues' formula."""
    angle = float(np.linalg.norm(rotation_vector))
    if angle < 1e-12:
        return np.eye(3) + skew(rotation_vector)
    k = skew(rotation_vector / angle)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def quat_to_matrix(quaternion: ArrayLike) -> FloatArray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(quaternion, dtype=float) / np.linalg.norm(quaternion)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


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

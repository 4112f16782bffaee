"""Redundancy task: point the head camera's optical axis at a target point.

With d the camera's optical axis (the +x axis of its site, world frame), c its position and
u = (p − c)/‖p − c‖ the unit direction to the target p, the pointing error is e = d × u
(‖e‖ = sin of the angle between them). The task asks the camera to rotate at ω = k·e, about
the two axes perpendicular to d only (rolling about the optical axis does not change where
the camera looks):

    [y_cᵀ; z_cᵀ] J_ω q̇ = k [y_cᵀ e; z_cᵀ e],

with J_ω the angular rows of the camera site's Jacobian and y_c, z_c its other two axes.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from vendemmia.robot.kinematics import Pose
from vendemmia.tasks.rows import EqualityRows
from vendemmia.validation import FloatArray, as_positive


@nb.njit(cache=True, nogil=True)
def gaze_rows_into(
    angular_jacobian: FloatArray,
    camera_position: FloatArray,
    camera_rotation: FloatArray,
    target: FloatArray,
    gain: float,
    weight: float,
    out_matrix: FloatArray,
    out_target: FloatArray,
) -> None:
    """Write ``weight`` times the two gaze rows and their targets into ``out_matrix`` (2×n)
    and ``out_target`` (2,).

    Args:
        angular_jacobian: J_ω, the angular rows of the camera site's Jacobian (3×n).
        camera_position, camera_rotation: the camera site's pose (m; 3×3 frame → world,
            optical axis = column 0).
        target: the point to look at (m, world frame).
        gain: k (1/s); weight: a scale on rows and targets (priority within a level).
    """
    ox = target[0] - camera_position[0]
    oy = target[1] - camera_position[1]
    oz = target[2] - camera_position[2]
    distance = np.sqrt(ox * ox + oy * oy + oz * oz)
    e = np.zeros(3)
    if distance >= 1e-6:
        ox, oy, oz = ox / distance, oy / distance, oz / distance
        dx, dy, dz = camera_rotation[0, 0], camera_rotation[1, 0], camera_rotation[2, 0]
        e[0] = dy * oz - dz * oy
        e[1] = dz * ox - dx * oz
        e[2] = dx * oy - dy * ox
    n = angular_jacobian.shape[1]
    for row in range(2):
        axis = row + 1  # the camera's y and z axes
        a0 = camera_rotation[0, axis]
        a1 = camera_rotation[1, axis]
        a2 = camera_rotation[2, axis]
        for j in range(n):
            out_matrix[row, j] = weight * (
                a0 * angular_jacobian[0, j]
                + a1 * angular_jacobian[1, j]
                + a2 * angular_jacobian[2, j]
            )
        out_target[row] = weight * gain * (a0 * e[0] + a1 * e[1] + a2 * e[2])


class GazeTask:
    """Two rows that turn a camera toward a point.

    Args:
        gain: k (1/s): the pointing error decays roughly as exp(−k t).
    """

    def __init__(self, gain: float = 4.0) -> None:
        self.gain = as_positive("gain", gain)

    def rows(self, jacobian: FloatArray, camera: Pose, target: FloatArray) -> EqualityRows:
        """Rows for a camera at ``camera`` (site Jacobian ``jacobian``, 6×n) and a target (m)."""
        n = jacobian.shape[1]
        matrix, rhs = np.empty((2, n)), np.empty(2)
        gaze_rows_into(
            np.ascontiguousarray(jacobian[3:], dtype=np.float64),
            np.asarray(camera.position, dtype=np.float64),
            np.asarray(camera.rotation, dtype=np.float64),
            np.asarray(target, dtype=np.float64),
            self.gain,
            1.0,
            matrix,
            rhs,
        )
        return EqualityRows(matrix, rhs)

    @staticmethod
    def pointing_error(camera: Pose, target: FloatArray) -> float:
        """Angle (rad) between the optical axis and the direction to the target."""
        offset = target - camera.position
        cosine = float(camera.rotation[:, 0] @ offset) / max(float(np.linalg.norm(offset)), 1e-12)
        return float(np.arccos(np.clip(cosine, -1.0, 1.0)))

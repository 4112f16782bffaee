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

import numpy as np

from vendemmia.geometry import cross3
from vendemmia.robot.kinematics import Pose
from vendemmia.tasks.rows import EqualityRows
from vendemmia.validation import FloatArray, as_positive


class GazeTask:
    """Two rows that turn a camera toward a point.

    Args:
        gain: k (1/s): the pointing error decays roughly as exp(−k t).
    """

    def __init__(self, gain: float = 4.0) -> None:
        self.gain = as_positive("gain", gain)

    def rows(self, jacobian: FloatArray, camera: Pose, target: FloatArray) -> EqualityRows:
        """Rows for a camera at ``camera`` (site Jacobian ``jacobian``, 6×n) and a target (m)."""
        offset = target - camera.position
        distance = float(np.linalg.norm(offset))
        axes = camera.rotation
        if distance < 1e-6:
            error = np.zeros(3)
        else:
            error = cross3(axes[:, 0], offset / distance)
        perpendicular = axes[:, 1:].T  # (2, 3): the camera's y and z axes
        return EqualityRows(perpendicular @ jacobian[3:], self.gain * (perpendicular @ error))

    @staticmethod
    def pointing_error(camera: Pose, target: FloatArray) -> float:
        """Angle (rad) between the optical axis and the direction to the target."""
        offset = target - camera.position
        cosine = float(camera.rotation[:, 0] @ offset) / max(float(np.linalg.norm(offset)), 1e-12)
        return float(np.arccos(np.clip(cosine, -1.0, 1.0)))

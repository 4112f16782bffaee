"""The tasks of the controller's hierarchy, built once from the robot and the configuration.

:class:`TickTasks` gathers what both tick engines are built from:

    box:          JointLimitsTask — CBF position limits ∩ velocity limits (Eq. 9–12)
    base:         PlanarBaseTask — a tracked base's (ẋ, ẏ) as one forward speed (exact)
    interaction:  per arm AdmittanceTask (Eq. 24) or HandGuidingTask (Eq. 25)
    redundancy:   GazeTask (weighted, when a point is given) and PostureTask

and the two facts of the robot the hierarchy needs beyond them: which joints keep a posture
row when the gaze is active (the head's joints are left to the gaze) and the head camera.
"""

from __future__ import annotations

import mujoco
import numpy as np

from vendemmia.control.config import ControllerConfig
from vendemmia.robot.kinematics import Kinematics
from vendemmia.tasks.admittance import AdmittanceTask
from vendemmia.tasks.gaze import GazeTask
from vendemmia.tasks.hand_guiding import HandGuidingTask
from vendemmia.tasks.joint_limits import JointLimitsTask
from vendemmia.tasks.planar_base import PlanarBaseTask
from vendemmia.tasks.posture import PostureTask

__all__ = ["TickTasks"]


class TickTasks:
    """The task objects of one controller (module docstring).

    Args:
        kinematics: the robot's kinematics (limits, nominal posture, sites).
        config: gains and period.

    Attributes:
        joint_limits, admittance, hand_guiding, posture, gaze: the tasks.
        base: the tracked base's task, or None (no base, or a holonomic one: three ordinary
            joints).
        gaze_weight: the gaze rows' weight over the posture rows in the redundancy level.
        posture_rows_with_gaze: the joints that keep a posture row when the gaze is active.
        head_site: the head camera's site id, or None.
        n_u: the size of the solver's variable u (n, or n − 1 with a tracked base).
    """

    def __init__(self, kinematics: Kinematics, config: ControllerConfig) -> None:
        kin = kinematics
        self.kinematics = kin
        prismatic = kin.model.jnt_type[kin.joint_ids] == mujoco.mjtJoint.mjJNT_SLIDE
        margin = np.where(prismatic, config.linear_limit_margin, config.limit_margin)
        self.joint_limits = JointLimitsTask(kin.limits, config.dt, config.cbf_gain, margin)
        self.admittance = AdmittanceTask(config.dt, config.gains)
        self.hand_guiding = HandGuidingTask(config.dt, config.gains)
        self.posture = PostureTask(kin.nominal_posture, kin.limits, config.posture_gain)
        self.gaze = GazeTask(config.gaze_gain)
        self.gaze_weight = config.gaze_weight
        self.base: PlanarBaseTask | None = None
        tracked = kin.description.tracked_base
        if tracked is not None:
            x, y, yaw = (kin.description.joints.index(j) for j in tracked)
            self.base = PlanarBaseTask(kin.n, x, y, yaw)
        self.head_site = kin.head_camera_site_id
        self.posture_rows_with_gaze = np.flatnonzero(~self._head_only_joints()).astype(np.int64)
        self.n_u = kin.n - (self.base is not None)

    def _head_only_joints(self) -> np.ndarray:
        """Joints that move the head camera but no end-effector (the head's pan and tilt)."""
        kin = self.kinematics
        if self.head_site is None:
            return np.zeros(kin.n, dtype=bool)
        kin.update_unchecked(kin.nominal_posture)
        camera = np.abs(kin.site_jacobian(self.head_site)).sum(axis=0) > 1e-9
        tools = np.abs(kin.tcp_jacobian()).sum(axis=0) > 1e-9
        return camera & ~tools

"""Tasks of the hierarchy, one per module; each returns its rows (or a box) for one tick."""

from vendemmia.tasks.admittance import AdmittanceGains, AdmittanceTask
from vendemmia.tasks.gaze import GazeTask
from vendemmia.tasks.hand_guiding import HandGuidingTask
from vendemmia.tasks.joint_limits import JointLimitsTask
from vendemmia.tasks.planar_base import PlanarBaseTask
from vendemmia.tasks.posture import PostureTask
from vendemmia.tasks.rows import EqualityRows, VelocityBox

__all__ = [
    "AdmittanceGains",
    "AdmittanceTask",
    "EqualityRows",
    "GazeTask",
    "HandGuidingTask",
    "JointLimitsTask",
    "PlanarBaseTask",
    "PostureTask",
    "VelocityBox",
]

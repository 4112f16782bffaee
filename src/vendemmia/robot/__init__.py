"""Robot models and their kinematics."""

from vendemmia.robot.description import ArmDescription, RobotDescription
from vendemmia.robot.farming_robot import (
    farming_robot_description,
    farming_robot_mjcf,
    farming_robot_model,
)
from vendemmia.robot.kinematics import JointLimits, Kinematics, Pose

__all__ = [
    "ArmDescription",
    "JointLimits",
    "Kinematics",
    "Pose",
    "RobotDescription",
    "farming_robot_description",
    "farming_robot_mjcf",
    "farming_robot_model",
]

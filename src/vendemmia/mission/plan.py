"""The harvest's waypoints (paper Section III-B), as TCP poses in the world frame.

From a cut point: *pre-grasp* at ``pre_grasp_distance`` back from the cut pose along the
approach direction; *grasp*, the cut pose itself (the stem between the jaws, the blade on the
cut point: :func:`vendemmia.robot.tool.cut_pose`); after the cut, *lift* back out of the
canopy and up; *place*
over the container, the TCP's approach axis turned toward it; *retreat* to the pose the arm
observed from. The approach is horizontal, from the robot toward the bunch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from vendemmia.robot.farming_robot import (
    JAW_HALF_HEIGHT,
    JOINT_NAMES,
    NOMINAL_ARM,
    arm_joint_names,
)
from vendemmia.robot.kinematics import Pose
from vendemmia.robot.tool import cut_pose, horizontal_approach
from vendemmia.validation import FloatArray

UP = np.array([0.0, 0.0, 1.0])

# The observation posture of each arm (joints 1–7, rad): the TCP ≈ 0.55 m ahead, 0.3 m to its
# side and 0.95 m high, pitched 0.8 rad down, inside every joint limit; the arms are then
# below the head camera's view of the fruit zone.
OBSERVATION_ARM = {
    "right": (-0.384, -0.658, 0.097, 1.852, -0.452, -0.391, 0.132),
    "left": (0.384, -0.658, -0.097, 1.852, 0.452, -0.391, -0.132),
}


def with_arm(q: ArrayLike, arm: str, values: Sequence[float]) -> FloatArray:
    """A copy of ``q`` (21,) with ``arm``'s seven joints set to ``values`` (rad)."""
    out = np.array(q, dtype=float)
    out[[JOINT_NAMES.index(n) for n in arm_joint_names(arm)]] = values
    return out


def starts_for_ik(q: ArrayLike, arm: str) -> tuple[FloatArray, FloatArray]:
    """Where an inverse kinematics for ``arm`` starts: the current joints, then the arm at
    its working posture (an arm folded at observation can leave the local solver in a poor
    minimum)."""
    return np.array(q, dtype=float), with_arm(q, arm, NOMINAL_ARM)


def grasp_pose(cut_point: ArrayLike, approach: ArrayLike,
               stem_direction: ArrayLike = UP) -> Pose:
    """The cut pose for ``cut_point`` approached along ``approach``."""
    position, rotation = cut_pose(cut_point, stem_direction, approach)
    return Pose(position, rotation)


def stem_drop(grasp: Pose, bunch_top: ArrayLike, wanted: float, berry_clearance: float
              ) -> float:
    """How far (m) ``grasp`` may move down the stem: ``wanted``, at most as far as keeps the
    fingers' lower edge (JAW_HALF_HEIGHT below the TCP) ``berry_clearance`` above the bunch's
    top (world, m: where its berries begin); never negative."""
    down = float(grasp.rotation[2, 2])  # the stem's vertical share (the TCP's z points up it)
    height = float(grasp.position[2] - np.asarray(bunch_top, dtype=float)[2]) - berry_clearance
    room = height / max(down, 0.5) - JAW_HALF_HEIGHT
    return float(min(wanted, max(room, 0.0)))


def down_the_stem(grasp: Pose, distance: float) -> Pose:
    """``grasp`` moved ``distance`` (m) down the stem (the TCP's −z): the cut point lies just
    below the cane, and a cut lower on the peduncle frees the bunch as well while keeping
    the fingers clear of the cane."""
    return Pose(grasp.position - distance * grasp.rotation[:, 2], grasp.rotation.copy())


def pre_grasp_pose(grasp: Pose, distance: float) -> Pose:
    """``distance`` (m) back from ``grasp`` along its approach axis (the TCP's x)."""
    return Pose(grasp.position - distance * grasp.rotation[:, 0], grasp.rotation.copy())


def lift_pose(grasp: Pose, back: float, height: float) -> Pose:
    """Out of the canopy with the cut bunch: ``back`` (m) along the approach axis toward the
    robot and ``height`` (m) up (straight up, the cane the bunch hung from is in the way)."""
    return Pose(grasp.position - back * grasp.rotation[:, 0] + height * UP,
                grasp.rotation.copy())


def place_pose(container_center: ArrayLike, inner_half: ArrayLike, rim_height: float,
               height: float, origin: ArrayLike, margin: float = 0.05) -> Pose:
    """Over the container, ``height`` above its rim, at the point of its opening (shrunk by
    ``margin``) nearest ``origin`` (the arm's shoulder: the far side of the crate may be out
    of an arm's reach); the TCP's approach axis horizontal from ``origin`` toward it and its
    z up (the bunch hangs below)."""
    c = np.asarray(container_center, dtype=float)
    half = np.maximum(np.asarray(inner_half, dtype=float) - margin, 0.0)
    xy = c + np.clip(np.asarray(origin, dtype=float)[:2] - c, -half, half)
    point = np.array([xy[0], xy[1], rim_height + height])
    _, rotation = cut_pose(point, UP, horizontal_approach(point, origin))
    return Pose(point, rotation)

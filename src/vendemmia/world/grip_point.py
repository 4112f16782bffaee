"""Where a person grips a peduncle with the robot's gripper: the operator's goal pose.

The shoot a bunch hangs from runs on past the peduncle's junction, about a centimetre behind
the peduncle and diverging from it slowly: fingers closed just below the junction often meet
it and stop short. Lower down, the berries begin at the rachis top. A person guiding the tool
sees both: the blades go ``drop`` (``OperatorConfig.grip_drop``) below the true cut point
(CUT_BELOW_CANE below the junction), unless that would bring the fingers' lower edge
(JAW_HALF_HEIGHT below the TCP) within :data:`BERRY_MARGIN` of the rachis top (L below the
junction, L the peduncle's length along it); never above the cut point.
"""

from __future__ import annotations

import numpy as np

from vendemmia.errors import InputError
from vendemmia.robot.farming_robot import BLADE_OFFSET, JAW_HALF_HEIGHT
from vendemmia.robot.tool import cut_pose, horizontal_approach
from vendemmia.validation import FloatArray
from vendemmia.world.scenario import CUT_BELOW_CANE

BERRY_MARGIN = 0.01  # m above the rachis top for the fingers' lower edge (berries, shoulders)


def grip_depth(length: float, drop: float) -> float:
    """How far below the junction (m) the blades close on a peduncle ``length`` m long, at
    most ``drop`` (m) below the cut point."""
    lowest = length - BERRY_MARGIN - JAW_HALF_HEIGHT - BLADE_OFFSET
    return max(CUT_BELOW_CANE, min(CUT_BELOW_CANE + drop, lowest))


def grip_pose(peduncle: FloatArray, robot_point: FloatArray, drop: float
              ) -> tuple[FloatArray, FloatArray]:
    """The TCP pose (position (3,), rotation (3, 3); world) a person chooses on the peduncle
    polyline ``peduncle`` (k, 3, from the junction down), approached horizontally from
    ``robot_point`` (see the module docstring). The stem's line is its top segment's, from
    the junction (the lower segments bend where the tool pushes them)."""
    if len(peduncle) < 2:
        raise InputError("peduncle", f"needs at least two points, got {len(peduncle)}")
    length = float(np.linalg.norm(np.diff(peduncle, axis=0), axis=1).sum())
    up = peduncle[0] - peduncle[1]
    up = up / max(float(np.linalg.norm(up)), 1e-12)
    point = peduncle[0] - grip_depth(length, drop) * up
    return cut_pose(point, up, horizontal_approach(point, robot_point))

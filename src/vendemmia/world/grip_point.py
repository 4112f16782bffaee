"""Where a person grips a peduncle with the robot's gripper: the operator's goal pose.

The shoot a bunch hangs from runs on past the peduncle's junction, about a centimetre behind
the peduncle and diverging from it slowly: fingers closed just below the junction often meet
it and stop short. Lower down, the berries begin at the rachis top. A person guiding the tool
sees both: the blades go ``drop`` (``OperatorConfig.grip_drop``) below the true cut point
(CUT_BELOW_CANE below the junction), unless that would bring the fingers' lower edge
(JAW_HALF_HEIGHT below the TCP) within :data:`BERRY_MARGIN` of the rachis top (L below the
junction, L the peduncle's length along it); never above the cut point.

Asked again about a bunch, a person has seen the fingers fail at that grip (a shoot or a cane
between them stops them) and looks at the canes around the stem (:func:`clear_grip`): of the
approaches turned about the stem (:data:`GRIP_TURNS`) and the grips :data:`GRIP_SHIFT` higher,
the one that keeps the canes farthest from the fingers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from vendemmia.errors import InputError
from vendemmia.geometry import rotation_exp
from vendemmia.robot.farming_robot import (
    BLADE_OFFSET,
    FINGER_HALF_THICKNESS,
    JAW_DEPTH,
    JAW_HALF_HEIGHT,
    JAW_HALF_OPENING,
)
from vendemmia.robot.tool import cut_pose, horizontal_approach
from vendemmia.validation import FloatArray
from vendemmia.world.scenario import CUT_BELOW_CANE
from vendemmia.world.scene_spec import CaneSpec

BERRY_MARGIN = 0.01  # m above the rachis top for the fingers' lower edge (berries, shoulders)
GRIP_TURNS = (0.0, 0.3, -0.3, 0.6, -0.6, 0.9, -0.9)  # rad about the stem, approaches considered
GRIP_SHIFT = 0.009  # m up the stem, the other grip height considered
NEAR_CANE = 0.2  # m from the junction: the canes farther away cannot reach the fingers
# The fingers' volume, a box in the TCP frame (x approach, y closing, z along the stem, the
# TCP at the fingertips): the open fingers and the room between them, up to the blades'
# plane. Its centre and half extents (m).
_BOX_CENTRE = np.array([-0.5 * JAW_DEPTH, 0.0, 0.5 * (BLADE_OFFSET - JAW_HALF_HEIGHT)])
_BOX_HALF = np.array([0.5 * JAW_DEPTH, JAW_HALF_OPENING + 2 * FINGER_HALF_THICKNESS,
                      0.5 * (BLADE_OFFSET + JAW_HALF_HEIGHT)])
_CANE_STEP = 0.002  # m between the points a cane's axis is sampled at


def grip_depth(length: float, drop: float) -> float:
    """How far below the junction (m) the blades close on a peduncle ``length`` m long, at
    most ``drop`` (m) below the cut point."""
    lowest = length - BERRY_MARGIN - JAW_HALF_HEIGHT - BLADE_OFFSET
    return max(CUT_BELOW_CANE, min(CUT_BELOW_CANE + drop, lowest))


def _stem(peduncle: FloatArray) -> tuple[float, FloatArray]:
    """The polyline's length (m) and its top segment's unit direction toward the junction."""
    if len(peduncle) < 2:
        raise InputError("peduncle", f"needs at least two points, got {len(peduncle)}")
    length = float(np.linalg.norm(np.diff(peduncle, axis=0), axis=1).sum())
    up = peduncle[0] - peduncle[1]
    return length, up / max(float(np.linalg.norm(up)), 1e-12)


def grip_pose(peduncle: FloatArray, robot_point: FloatArray, drop: float, turn: float = 0.0,
              depth: float | None = None) -> tuple[FloatArray, FloatArray]:
    """The TCP pose (position (3,), rotation (3, 3); world) a person chooses on the peduncle
    polyline ``peduncle`` (k, 3, from the junction down), approached horizontally from
    ``robot_point`` turned ``turn`` rad about the stem, the blades ``depth`` m below the
    junction (default :func:`grip_depth`; see the module docstring). The stem's line is its
    top segment's, from the junction (the lower segments bend where the tool pushes them)."""
    length, up = _stem(peduncle)
    point = peduncle[0] - (grip_depth(length, drop) if depth is None else depth) * up
    approach = horizontal_approach(point, robot_point)
    if turn != 0.0:
        approach = rotation_exp(turn * up) @ approach
    return cut_pose(point, up, approach)


def cane_segments(canes: Sequence[CaneSpec]) -> FloatArray:
    """The scene's canes as (M, 7) rows: start (3), end (3), radius (m, world)."""
    return np.array([[*c.start, *c.end, c.radius] for c in canes], dtype=float).reshape(-1, 7)


def cane_clearance(position: FloatArray, rotation: FloatArray, canes: FloatArray) -> float:
    """The smallest distance (m) from the fingers' volume at the TCP pose (``position``,
    ``rotation``) to the surface of the canes (M, 7: start (3), end (3), radius; world),
    negative where one reaches in; inf without canes."""
    gap = math.inf
    for row in np.asarray(canes, dtype=float).reshape(-1, 7):
        start, end = (row[:3] - position) @ rotation, (row[3:6] - position) @ rotation
        n = max(2, math.ceil(float(np.linalg.norm(end - start)) / _CANE_STEP) + 1)
        axis = start + np.linspace(0.0, 1.0, n)[:, None] * (end - start)
        q = np.abs(axis - _BOX_CENTRE) - _BOX_HALF  # the box's signed distance, per point
        signed = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
        gap = min(gap, float(signed.min()) - row[6])
    return gap


def _near(canes: FloatArray, point: FloatArray, distance: float) -> FloatArray:
    """The canes (M, 7) whose axis passes within ``distance`` (m) of ``point``."""
    start, axis = canes[:, :3], canes[:, 3:6] - canes[:, :3]
    t = np.clip(np.einsum("mk,mk->m", point - start, axis)
                / np.maximum(np.einsum("mk,mk->m", axis, axis), 1e-12), 0.0, 1.0)
    return canes[np.linalg.norm(start + t[:, None] * axis - point, axis=1) <= distance]


def clear_grip(peduncle: FloatArray, robot_point: FloatArray, drop: float,
               canes: FloatArray) -> tuple[float, float]:
    """The grip a person chooses with the canes in sight: ``(turn, depth)`` for
    :func:`grip_pose`, of :data:`GRIP_TURNS` × (the usual depth, GRIP_SHIFT higher), the one
    with the canes (M, 7; :func:`cane_clearance`) farthest from the fingers (the earlier one
    of equals)."""
    length, _ = _stem(peduncle)
    usual = grip_depth(length, drop)
    canes = _near(np.asarray(canes, dtype=float).reshape(-1, 7), peduncle[0], NEAR_CANE)
    depths = (usual,) if usual - GRIP_SHIFT < CUT_BELOW_CANE else (usual, usual - GRIP_SHIFT)
    best, best_gap = (0.0, usual), -math.inf
    for turn in GRIP_TURNS:
        for depth in depths:
            gap = cane_clearance(*grip_pose(peduncle, robot_point, drop, turn, depth), canes)
            if gap > best_gap:
                best, best_gap = (turn, depth), gap
    return best

"""Where to put a wrist camera for the second look at a bunch's peduncle (Section III-B).

The head camera gives a first estimate of a bunch; when its peduncle is not seen (a leaf in
front of it), one wrist camera is brought close and looks again. The view is chosen from
perception's estimate alone (the head's :class:`~vendemmia.perception.BunchPerception`: its
predicted peduncle, or its cut point, and the bunch's top), never from the simulator:

- *look-at*: the predicted peduncle's middle (or the cut point when there is one) raised by
  ``LOOK_ABOVE``, so the cane above the junction is in the image too;
- *eye*: ``distance`` (≈ 0.3 m) from the look-at point, turned ``azimuth`` away from the
  line of sight of the camera that saw the bunch (whatever hid the peduncle from that camera
  lies on that line, near the peduncle) and ``elevation`` from the horizontal (slightly
  below: the canopy thickens upward, toward the wires). Candidates on both sides, the
  bunch's own side first (a bunch right of the robot's middle from its right);
- *arm*: the arm on the eye's side; its wrist camera is placed by inverse kinematics on the
  robot model (joint limits respected; from the current joints, else from the arm's working
  posture), and a candidate is kept only when the pose is reached within
  ``max_position_error`` and ``max_orientation_error``;
- *TCP pose*: the camera is rigid on the wrist, so the TCP pose that puts it there is the
  camera pose times the TCP ← camera transform read from the robot model; the harvest moves
  the TCP there with the controller.

Frames: world, z up; a camera looks along its mount's +x with image up along its +z;
quaternions (w, x, y, z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import InputError
from vendemmia.geometry import look_at_rotation, matrix_to_quat
from vendemmia.mission.plan import starts_for_ik
from vendemmia.perception.types import BunchPerception
from vendemmia.robot import farming_robot_model
from vendemmia.robot.farming_robot import ARMS, JOINT_NAMES
from vendemmia.validation import FloatArray, as_array, as_positive, as_vector
from vendemmia.world import reach

VIEW_DISTANCE = 0.3          # m, camera to look-at point
LOOK_ABOVE = 0.01            # m, look-at point above the predicted peduncle's middle
AZIMUTHS_DEG = (50.0, 40.0, 60.0, 30.0, 70.0)  # away from the first view's line of sight
ELEVATIONS_DEG = (-8.0, 0.0, -16.0, 8.0)       # from the horizontal (negative: below)
MAX_POSITION_ERROR = 0.01    # m, IK tolerance on the camera's position
MAX_ORIENTATION_ERROR = 0.1  # rad, IK tolerance on the camera's orientation


@dataclass(frozen=True)
class WristView:
    """A wrist-camera viewpoint and the robot pose that realises it (world frame).

    Attributes:
        arm: ``"left"`` or ``"right"``; ``camera`` its wrist camera's name.
        eye: (3,) camera position (m).
        look_at: (3,) the point the camera's optical axis passes through (m).
        camera_orientation: (4,) camera mount orientation (w, x, y, z): +x along the optical
            axis, +z image up.
        tcp_position: (3,) TCP position that puts the camera at ``eye`` (m).
        tcp_orientation: (4,) TCP orientation (w, x, y, z).
        q: (21,) joint positions of the IK solution (``JOINT_NAMES`` order).
        azimuth: rad, the eye's angle from the first view's line of sight, about world z
            (positive: counter-clockwise seen from above).
        elevation: rad, the eye's angle above the horizontal through the look-at point.
        position_error: m, IK residual of the camera's position.
        orientation_error: rad, IK residual of its orientation.
    """

    arm: str
    camera: str
    eye: FloatArray
    look_at: FloatArray
    camera_orientation: FloatArray
    tcp_position: FloatArray
    tcp_orientation: FloatArray
    q: FloatArray
    azimuth: float
    elevation: float
    position_error: float
    orientation_error: float


def _rot_z(angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def look_at_point(bunch: BunchPerception) -> FloatArray:
    """The point a wrist camera should look at for ``bunch`` (world, m)."""
    if not isinstance(bunch, BunchPerception):
        raise InputError("bunch", f"expected a BunchPerception, got {type(bunch).__name__}")
    if bunch.cut_point is not None:
        base = np.asarray(bunch.cut_point.position, dtype=float)
    else:
        base = np.asarray(bunch.predicted.position, dtype=float)
    return base + np.array([0.0, 0.0, LOOK_ABOVE])


def view_eye(look_at: ArrayLike, seen_from: ArrayLike, azimuth: float, elevation: float,
             distance: float = VIEW_DISTANCE) -> FloatArray:
    """The eye ``distance`` from ``look_at``: the horizontal direction toward ``seen_from``
    turned by ``azimuth`` about world z, raised by ``elevation`` (rad)."""
    target = as_vector("look_at", look_at, 3)
    origin = as_vector("seen_from", seen_from, 3)
    toward = origin - target
    toward[2] = 0.0
    norm = float(np.linalg.norm(toward))
    if norm < 1e-6:
        raise InputError("seen_from", "must not be straight above or below look_at")
    d = _rot_z(float(azimuth)) @ (toward / norm)
    d = math.cos(elevation) * d + math.sin(elevation) * np.array([0.0, 0.0, 1.0])
    return target + as_positive("distance", distance) * d


class WristViewPlanner:
    """Chooses wrist-camera viewpoints on a robot model (see module docstring).

    Args:
        model: the robot's MuJoCo model (default :func:`~vendemmia.robot.farming_robot_model`);
            it must have the joints ``JOINT_NAMES``, and per arm a ``{arm}_wrist_camera`` and
            a ``{arm}_tcp`` site on bodies rigidly connected.
        distance: m, camera to look-at point.
        azimuths_deg, elevations_deg: the candidate angles, in order of preference.
        max_position_error, max_orientation_error: IK tolerances (m, rad).
    """

    def __init__(self, model: mujoco.MjModel | None = None, distance: float = VIEW_DISTANCE,
                 azimuths_deg: tuple[float, ...] = AZIMUTHS_DEG,
                 elevations_deg: tuple[float, ...] = ELEVATIONS_DEG,
                 max_position_error: float = MAX_POSITION_ERROR,
                 max_orientation_error: float = MAX_ORIENTATION_ERROR) -> None:
        self.model = farming_robot_model() if model is None else model
        self.data = mujoco.MjData(self.model)
        self.distance = as_positive("distance", distance)
        self.azimuths = tuple(math.radians(as_positive("azimuths_deg", a))
                              for a in azimuths_deg)
        self.elevations = tuple(math.radians(float(e)) for e in elevations_deg)
        if not self.azimuths or not self.elevations:
            raise InputError("azimuths_deg", "need at least one azimuth and one elevation")
        if any(abs(e) >= 0.5 * math.pi for e in self.elevations):
            raise InputError("elevations_deg", "must lie strictly between -90 and 90")
        self.max_position_error = as_positive("max_position_error", max_position_error)
        self.max_orientation_error = as_positive("max_orientation_error",
                                                 max_orientation_error)
        self._qadr = self.model.jnt_qposadr[[self.model.joint(n).id for n in JOINT_NAMES]]
        self._tcp_from_camera = {arm: self._tcp_from_camera_of(arm) for arm in ARMS}

    def _tcp_from_camera_of(self, arm: str) -> FloatArray:
        """The 4×4 pose of the TCP in the camera mount's frame (rigid, from the model)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        mujoco.mj_kinematics(m, d)
        cam = m.camera(f"{arm}_wrist_camera").id
        body = int(m.cam_bodyid[cam])
        site = m.site(f"{arm}_tcp").id
        r_body = d.xmat[body].reshape(3, 3)
        cam_pos = d.xpos[body] + r_body @ m.cam_pos[cam]
        r_site = d.site_xmat[site].reshape(3, 3)
        out = np.eye(4)
        out[:3, :3] = r_body.T @ r_site
        out[:3, 3] = r_body.T @ (d.site_xpos[site] - cam_pos)
        return out

    def tcp_pose(self, arm: str, eye: ArrayLike, camera_rotation: FloatArray
                 ) -> tuple[FloatArray, FloatArray]:
        """TCP position (3,) and orientation (w, x, y, z) that put ``arm``'s wrist camera at
        ``eye`` with mount rotation ``camera_rotation`` (3×3, world)."""
        if arm not in ARMS:
            raise InputError("arm", f"expected one of {ARMS}, got {arm!r}")
        e = as_vector("eye", eye, 3)
        r = as_array("camera_rotation", camera_rotation, (3, 3))
        t = self._tcp_from_camera[arm]
        return e + r @ t[:3, 3], matrix_to_quat(r @ t[:3, :3])

    def candidates(self, bunch: BunchPerception, q: ArrayLike, seen_from: ArrayLike,
                   limit: int | None = None) -> list[WristView]:
        """Reachable viewpoints of ``bunch``, best first.

        Args:
            bunch: the first view's perception of the bunch.
            q: (21,) the robot's current joint positions (base pose, IK start).
            seen_from: (3,) world position of the camera of the first view.
            limit: stop after this many reachable viewpoints (None: all).
        """
        q0 = as_vector("q", q, len(JOINT_NAMES))
        target = look_at_point(bunch)
        eye0 = as_vector("seen_from", seen_from, 3)
        out: list[WristView] = []
        for azimuth, elevation, arm in self._order(target, eye0):
            view = self._solve(arm, q0, target, eye0, azimuth, elevation)
            if view is not None:
                out.append(view)
                if limit is not None and len(out) >= limit:
                    break
        return out

    def choose(self, bunch: BunchPerception, q: ArrayLike, seen_from: ArrayLike
               ) -> WristView | None:
        """The best reachable viewpoint of ``bunch`` (None when no arm reaches one)."""
        views = self.candidates(bunch, q, seen_from, limit=1)
        return views[0] if views else None

    def _order(self, target: FloatArray, seen_from: FloatArray
               ) -> list[tuple[float, float, str]]:
        """(azimuth, elevation, arm) in order of preference: per angle, the side away from
        the robot's middle first (a bunch on the right is seen from its right, by the right
        arm), each side by the arm on that side."""
        toward = seen_from - target
        # +azimuth turns the eye counter-clockwise: toward −y for a bunch in front (+x).
        ccw_side = "right" if toward[0] < 0.0 else "left"
        cw_side = "left" if ccw_side == "right" else "right"
        outer = 1.0 if (target[1] < 0.0) == (ccw_side == "right") else -1.0
        order = []
        for a in self.azimuths:
            for e in self.elevations:
                for sign in (outer, -outer):
                    arm = ccw_side if sign > 0 else cw_side
                    order.append((sign * a, e, arm))
        return order

    def _solve(self, arm: str, q0: FloatArray, target: FloatArray, seen_from: FloatArray,
               azimuth: float, elevation: float) -> WristView | None:
        eye = view_eye(target, seen_from, azimuth, elevation, self.distance)
        for start in starts_for_ik(q0, arm):
            q, pos_err, rot_err = reach.wrist_camera_view(self.model, self.data, start, arm,
                                                          eye, target)
            if pos_err <= self.max_position_error and rot_err <= self.max_orientation_error:
                break
        else:
            return None
        rot = look_at_rotation(target - eye)
        tcp_p, tcp_q = self.tcp_pose(arm, eye, rot)
        return WristView(arm, f"{arm}_wrist_camera", eye, target, matrix_to_quat(rot), tcp_p,
                         tcp_q, q, float(azimuth), float(elevation), pos_err, rot_err)

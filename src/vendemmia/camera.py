"""Camera intrinsics and RGB-D frames, shared by the world and by perception.

Conventions (decided here, once):

- Pixel coordinates ``(u, v)``: ``u`` is the column (to the right), ``v`` the row (down);
  integer values are pixel *centres*, so the image spans ``[-0.5, W - 0.5]`` horizontally.
- The camera frame is the **optical** frame, as in OpenCV: x right, y down, z forward (the
  viewing direction). ``camera_to_world`` is the 4×4 homogeneous transform that maps points
  from that frame to the world frame.
- Depth is metric **z-depth** (the z coordinate of the point in the optical frame, not the
  ray length), float32 metres; ``0`` marks an invalid pixel (no return, out of range, hole).
- Pinhole model without distortion: ``u = fx · x / z + cx``, ``v = fy · y / z + cy``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vendemmia.errors import InputError
from vendemmia.validation import FloatArray, as_array, as_positive


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of an image of ``width`` × ``height`` pixels (see module docstring).

    Attributes:
        width, height: image size in pixels (> 0).
        fx, fy: focal lengths in pixels (> 0).
        cx, cy: principal point in pixels (pixel-centre convention).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise InputError(name, f"must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        for name in ("fx", "fy"):
            object.__setattr__(self, name, as_positive(name, getattr(self, name)))
        for name in ("cx", "cy"):
            value = getattr(self, name)
            try:
                number = float(value)
            except (TypeError, ValueError) as exc:
                raise InputError(name, f"expected a number, got {type(value).__name__}") from exc
            if not math.isfinite(number):
                raise InputError(name, f"must be finite, got {value!r}")
            object.__setattr__(self, name, number)

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> CameraIntrinsics:
        """Square-pixel intrinsics of a camera with vertical field of view ``fovy_deg``.

        The principal point is the image centre, ``((W - 1) / 2, (H - 1) / 2)``, which is where
        an OpenGL (MuJoCo) projection puts the optical axis in the pixel-centre convention.
        """
        fovy = as_positive("fovy_deg", fovy_deg)
        if fovy >= 180.0:
            raise InputError("fovy_deg", f"must be < 180, got {fovy_deg!r}")
        if not isinstance(height, (int, np.integer)) or height <= 0:
            raise InputError("height", f"must be a positive integer, got {height!r}")
        f = 0.5 * float(height) / math.tan(math.radians(fovy) / 2.0)
        return cls(int(width), int(height), f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def matrix(self) -> FloatArray:
        """The 3×3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fovy_deg(self) -> float:
        """Vertical field of view in degrees."""
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.fy))

    def scaled(self, width: int, height: int) -> CameraIntrinsics:
        """The same optics resampled to another image size."""
        sx = width / self.width
        sy = height / self.height
        return CameraIntrinsics(
            width,
            height,
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
        )

    def project(self, points_camera: ArrayLike) -> FloatArray:
        """Pixel coordinates (N, 2) of optical-frame points (N, 3) with z > 0."""
        p = as_array("points_camera", points_camera, (None, 3))
        if (p[:, 2] <= 0.0).any():
            raise InputError("points_camera", "every point must have z > 0")
        return np.column_stack(
            [self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy]
        )

    def back_project(self, u: ArrayLike, v: ArrayLike, depth: ArrayLike) -> FloatArray:
        """Optical-frame points (N, 3) of pixels ``(u, v)`` at z-depth ``depth`` (all (N,))."""
        uu = np.asarray(u, dtype=np.float64).ravel()
        vv = np.asarray(v, dtype=np.float64).ravel()
        zz = np.asarray(depth, dtype=np.float64).ravel()
        if not (uu.shape == vv.shape == zz.shape):
            raise InputError("depth", "u, v and depth must have the same length")
        return np.column_stack(
            [(uu - self.cx) * zz / self.fx, (vv - self.cy) * zz / self.fy, zz]
        )


def _identity_pose() -> FloatArray:
    return np.eye(4)


@dataclass(frozen=True)
class RgbdFrame:
    """One RGB-D image with what is needed to put its pixels in the world.

    Attributes:
        rgb: (H, W, 3) uint8 colour image.
        depth: (H, W) float32 metric z-depth in metres, 0 = invalid.
        intrinsics: the pinhole intrinsics of both images (they are registered).
        camera_to_world: 4×4 pose of the optical frame (x right, y down, z forward).
        name: the camera's name.
        time: acquisition time in seconds (simulation time for the simulated world).
    """

    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]
    intrinsics: CameraIntrinsics
    camera_to_world: FloatArray = field(default_factory=_identity_pose)
    name: str = ""
    time: float = 0.0

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height, self.intrinsics.width
        rgb = np.asarray(self.rgb)
        if rgb.shape != (h, w, 3) or rgb.dtype != np.uint8:
            raise InputError("rgb", f"expected uint8 of shape ({h}, {w}, 3), got "
                             f"{rgb.dtype} {rgb.shape}")
        depth = np.asarray(self.depth)
        if depth.shape != (h, w):
            raise InputError("depth", f"expected shape ({h}, {w}), got {depth.shape}")
        if depth.dtype != np.float32:
            depth = depth.astype(np.float32)
        # Two reductions instead of two masks: a NaN fails the first test, +Inf the second.
        if depth.size and not (depth.min() >= 0.0 and depth.max() < np.inf):
            raise InputError("depth", "must be finite and >= 0 (0 = invalid)")
        pose = as_array("camera_to_world", self.camera_to_world, (4, 4))
        rotation = pose[:3, :3]
        if (
            not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6)
            or not np.allclose(pose[3], (0.0, 0.0, 0.0, 1.0))
            or np.linalg.det(rotation) < 0.0
        ):
            raise InputError("camera_to_world", "not a rigid homogeneous transform")
        object.__setattr__(self, "rgb", rgb)
        object.__setattr__(self, "depth", depth)
        object.__setattr__(self, "camera_to_world", pose)
        object.__setattr__(self, "time", float(self.time))

    @property
    def valid(self) -> NDArray[np.bool_]:
        """(H, W) mask of pixels with a depth reading."""
        return self.depth > 0.0

    @property
    def position(self) -> FloatArray:
        """The camera's optical centre in the world frame."""
        return self.camera_to_world[:3, 3].copy()

    def points_camera(self, mask: ArrayLike | None = None) -> FloatArray:
        """Optical-frame points (N, 3) of the valid pixels (inside ``mask`` if given)."""
        select = self.valid
        if mask is not None:
            m = np.asarray(mask, dtype=bool)
            if m.shape != select.shape:
                raise InputError("mask", f"expected shape {select.shape}, got {m.shape}")
            select = select & m
        v, u = np.nonzero(select)
        return self.intrinsics.back_project(u, v, self.depth[v, u])

    def points_world(self, mask: ArrayLike | None = None) -> FloatArray:
        """World-frame points (N, 3) of the valid pixels (inside ``mask`` if given)."""
        p = self.points_camera(mask)
        return p @ self.camera_to_world[:3, :3].T + self.camera_to_world[:3, 3]

    def pixel_to_world(self, u: ArrayLike, v: ArrayLike, depth: ArrayLike) -> FloatArray:
        """World points (N, 3) of pixels ``(u, v)`` at the given z-depths."""
        p = self.intrinsics.back_project(u, v, depth)
        return p @ self.camera_to_world[:3, :3].T + self.camera_to_world[:3, 3]

    def world_to_pixel(self, points_world: ArrayLike) -> FloatArray:
        """Pixel coordinates (N, 2) of world points in front of the camera."""
        p = as_array("points_world", points_world, (None, 3))
        r = self.camera_to_world[:3, :3]
        t = self.camera_to_world[:3, 3]
        return self.intrinsics.project((p - t) @ r)

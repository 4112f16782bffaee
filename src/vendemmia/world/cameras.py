"""Headless rendering of the simulated cameras: RGB, metric depth and segmentation.

One OpenGL context and one MuJoCo render context per image size (reused across frames). RGB
and depth come from a *single* render pass (colour and depth buffers read together), which
halves the cost of an RGB-D frame compared with two ``mujoco.Renderer`` calls.

Backend: EGL (headless GPU or Mesa), falling back to OSMesa. ``MUJOCO_GL`` is set to ``egl``
when unset, but the backend module is imported directly, so this works even when ``mujoco``
was imported before this module.

Depth: MuJoCo's non-linear depth buffer is converted to metric z-depth (distance along the
optical axis). Background (the sky box and the far plane) becomes 0 (invalid).

Sky: with ``sky=(top, bottom)`` colours the RGB-D renders leave MuJoCo's sky box out (on the
software rasteriser it costs ≈ 5 ms per 640×480 frame: a cube-mapped full-screen pass under the
scene) and paint the background pixels afterwards with the same vertical gradient,
``bottom + (top − bottom) · (0.5 + 0.45 sin e)``, e the elevation of the pixel's ray (fitted to
MuJoCo's ``gradient`` sky box: within 2 of 255 grey levels, 0.5 on average); ≈ 0.5 ms.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from vendemmia.camera import CameraIntrinsics
from vendemmia.errors import ConfigurationError, InputError
from vendemmia.validation import FloatArray

# MuJoCo cameras look along their −z with y up; the optical frame looks along +z with y down.
MJ_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


def _gl_context_class() -> type:
    """The GLContext class of the first headless backend that imports."""
    wanted = os.environ.get("MUJOCO_GL", "egl").lower()
    order = ["egl", "osmesa"] if wanted != "osmesa" else ["osmesa", "egl"]
    if wanted == "glfw":
        order = ["glfw", "egl", "osmesa"]
    errors = []
    for backend in order:
        try:
            if backend == "egl":
                from mujoco.egl import GLContext
            elif backend == "osmesa":
                from mujoco.osmesa import GLContext
            else:
                from mujoco.glfw import GLContext
            return GLContext
        except Exception as exc:  # any import/driver failure: try the next backend
            errors.append(f"{backend}: {exc}")
    raise ConfigurationError("no headless OpenGL backend available (" + "; ".join(errors) + ")")


@dataclass
class _Target:
    gl: object
    context: mujoco.MjrContext
    rect: mujoco.MjrRect
    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]
    scratch: NDArray[np.float32]
    background: NDArray[np.bool_]


@dataclass(frozen=True)
class _Rays:
    """A camera's unit rays in its optical frame through a coarse grid of image points (the
    sample points of a bilinear up-sampling to the full image): x, y, z, each (h, w)."""

    x: NDArray[np.float64]
    y: NDArray[np.float64]
    z: NDArray[np.float64]


SKY_GRID_PX = 8  # the sky's colour is computed every 8 pixels and interpolated (error < 0.5)


class CameraRenderer:
    """Renders the model's cameras; one GL context per (width, height), created on demand."""

    def __init__(self, model: mujoco.MjModel, max_geom: int = 4000,
                 hidden_groups: tuple[int, ...] = (1,),
                 sky: tuple[ArrayLike, ArrayLike] | None = None) -> None:
        """``sky``: (top, bottom) RGB in [0, 1] of the model's gradient sky box, to paint the
        sky instead of rendering it (see the module docstring); None renders the sky box."""
        self._model = model
        self._hidden = tuple(hidden_groups)
        self._sky: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        if sky is not None:  # colour (0–255) = base + slope · sin(e)
            top = 255.0 * np.clip(np.asarray(sky[0], dtype=np.float64), 0.0, 1.0)
            bottom = 255.0 * np.clip(np.asarray(sky[1], dtype=np.float64), 0.0, 1.0)
            self._sky = (0.5 * (top + bottom), 0.45 * (top - bottom))
        self._rays: dict[tuple[int, int, int], _Rays] = {}
        self._scene = mujoco.MjvScene(model, maxgeom=max_geom)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._targets: dict[tuple[int, int], _Target] = {}
        self._gl_class: type | None = None
        extent = model.stat.extent
        self._znear = float(model.vis.map.znear * extent)
        self._zfar = float(model.vis.map.zfar * extent)

    # -- contexts ----------------------------------------------------------------------------

    def _target(self, width: int, height: int) -> _Target:
        key = (width, height)
        target = self._targets.get(key)
        if target is not None:
            target.gl.make_current()  # type: ignore[attr-defined]
            return target
        vis = self._model.vis.global_
        if width > vis.offwidth or height > vis.offheight:
            raise InputError(
                "width", f"{width}x{height} exceeds the offscreen buffer "
                f"{vis.offwidth}x{vis.offheight}"
            )
        if self._gl_class is None:
            self._gl_class = _gl_context_class()
        gl = self._gl_class(width, height)
        gl.make_current()
        context = mujoco.MjrContext(self._model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, context)
        target = _Target(
            gl=gl,
            context=context,
            rect=mujoco.MjrRect(0, 0, width, height),
            rgb=np.empty((height, width, 3), dtype=np.uint8),
            depth=np.empty((height, width), dtype=np.float32),
            scratch=np.empty((height, width), dtype=np.float32),
            background=np.empty((height, width), dtype=bool),
        )
        self._targets[key] = target
        return target

    def close(self) -> None:
        """Free every GL context."""
        for target in self._targets.values():
            try:
                target.gl.make_current()  # type: ignore[attr-defined]
                target.context.free()
                target.gl.free()  # type: ignore[attr-defined]
            except Exception:  # already torn down at interpreter exit
                pass
        self._targets.clear()

    def __del__(self) -> None:
        self.close()

    # -- queries -----------------------------------------------------------------------------

    def camera_id(self, name: str) -> int:
        """Id of the camera called ``name`` (InputError naming ``camera`` if unknown)."""
        if not isinstance(name, str):
            raise InputError("camera", f"expected a camera name, got {type(name).__name__}")
        cam = mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_CAMERA, name)
        if cam < 0:
            names = [self._model.camera(i).name for i in range(self._model.ncam)]
            raise InputError("camera", f"unknown camera {name!r} (have {names})")
        return cam

    def intrinsics(self, camera: str, width: int, height: int) -> CameraIntrinsics:
        """Intrinsics of ``camera`` at ``width`` × ``height``."""
        cam = self.camera_id(camera)
        return CameraIntrinsics.from_fovy(width, height, float(self._model.cam_fovy[cam]))

    @staticmethod
    def camera_to_world(data: mujoco.MjData, cam: int) -> FloatArray:
        """4×4 pose of the camera's optical frame (x right, y down, z forward) in the world."""
        pose = np.eye(4)
        pose[:3, :3] = data.cam_xmat[cam].reshape(3, 3) @ MJ_TO_OPTICAL
        pose[:3, 3] = data.cam_xpos[cam]
        return pose

    # -- rendering ---------------------------------------------------------------------------

    def _update(self, data: mujoco.MjData, cam: int, groups: tuple[int, ...] | None,
                segmentation: bool) -> None:
        self._camera.fixedcamid = cam
        option = self._option
        if groups is None:
            option.geomgroup[:] = 1
            for g in self._hidden:
                option.geomgroup[g] = 0
        else:
            option.geomgroup[:] = 0
            for g in groups:
                option.geomgroup[g] = 1
        option.sitegroup[:] = 0
        mujoco.mjv_updateScene(
            self._model, data, option, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL,
            self._scene,
        )
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segmentation
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segmentation
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = not segmentation and self._sky is None

    def render_rgbd(
        self, data: mujoco.MjData, camera: str, width: int, height: int
    ) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """Colour (H, W, 3) uint8 and clean metric z-depth (H, W) float32 in m (0 = background).
        """
        cam = self.camera_id(camera)
        target = self._target(width, height)
        self._update(data, cam, None, segmentation=False)
        mujoco.mjr_render(target.rect, self._scene, target.context)
        mujoco.mjr_readPixels(target.rgb, target.depth, target.rect, target.context)
        rgb = np.flipud(target.rgb).copy()
        d = np.flipud(target.depth)
        near, far = self._znear, self._zfar
        # Background: the far plane and the sky box (drawn at ≈ 0.6–0.7 zfar; the scene itself
        # ends well before 0.5 zfar), i.e. buffer values beyond that of z = 0.5 zfar.
        background = np.greater(d, np.float32((far - 2.0 * near) / (far - near)),
                                out=target.background)
        # OpenGL depth buffer value d ∈ [0, 1] → eye-space z, in float32 (the buffer's own
        # precision; the rounding error is ≈ 0.1 mm at 3 m, far below the sensor noise).
        denominator = np.multiply(d, np.float32(near - far), out=target.scratch)
        denominator += np.float32(far)
        z = np.divide(np.float32(near * far), denominator, dtype=np.float32)
        np.copyto(z, np.float32(0.0), where=background)
        if self._sky is not None:
            self._paint_sky(rgb, background, data, cam, width, height)
        return rgb, z

    def _paint_sky(self, rgb: NDArray[np.uint8], background: NDArray[np.bool_],
                   data: mujoco.MjData, cam: int, width: int, height: int) -> None:
        """Fill the background pixels of ``rgb`` with the sky's gradient (module docstring).

        The gradient is smooth: it is computed on a coarse grid, up-sampled bilinearly and
        copied through the background mask (≈ 0.5 ms at 640×480, whatever the sky's share).
        """
        if self._sky is None:
            return
        rays = self._sky_rays(cam, width, height)
        r = data.cam_xmat[cam].reshape(3, 3) @ MJ_TO_OPTICAL  # optical frame → world
        sin_e = r[2, 0] * rays.x + r[2, 1] * rays.y + r[2, 2] * rays.z  # world z of the ray
        base, slope = self._sky
        coarse = base + slope * sin_e[:, :, None]
        coarse = np.clip(np.rint(coarse), 0, 255).astype(np.uint8)
        sky = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_LINEAR)
        cv2.copyTo(sky, background.view(np.uint8), rgb)

    def _sky_rays(self, cam: int, width: int, height: int) -> _Rays:
        key = (cam, width, height)
        rays = self._rays.get(key)
        if rays is None:
            k = CameraIntrinsics.from_fovy(width, height, float(self._model.cam_fovy[cam]))
            cw = -(-width // SKY_GRID_PX)
            ch = -(-height // SKY_GRID_PX)
            # Where cv2.resize (INTER_LINEAR) samples the coarse image, in full-image pixels.
            u = (np.arange(cw) + 0.5) * (width / cw) - 0.5
            v = (np.arange(ch) + 0.5) * (height / ch) - 0.5
            x = np.broadcast_to((u - k.cx) / k.fx, (ch, cw))
            y = np.broadcast_to(((v - k.cy) / k.fy)[:, None], (ch, cw))
            inv = 1.0 / np.sqrt(x**2 + y**2 + 1.0)
            rays = _Rays(x * inv, y * inv, inv)
            self._rays[key] = rays
        return rays

    def render_segmentation(
        self,
        data: mujoco.MjData,
        camera: str,
        width: int,
        height: int,
        groups: tuple[int, ...] | None = None,
    ) -> NDArray[np.int32]:
        """(H, W) geom id of each pixel (−1 = background); only ``groups`` drawn if given."""
        cam = self.camera_id(camera)
        target = self._target(width, height)
        self._update(data, cam, groups, segmentation=True)
        mujoco.mjr_render(target.rect, self._scene, target.context)
        mujoco.mjr_readPixels(target.rgb, None, target.rect, target.context)
        image = np.flipud(target.rgb).astype(np.int64)
        segid = image[:, :, 0] + (image[:, :, 1] << 8) + (image[:, :, 2] << 16)
        ngeom = self._scene.ngeom
        lut = np.full(ngeom + 1, -1, dtype=np.int32)
        for i in range(ngeom):
            g = self._scene.geoms[i]
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        segid = np.clip(segid, 0, ngeom)
        return lut[segid]

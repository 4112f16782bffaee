"""Headless rendering of the simulated cameras: RGB, metric depth and segmentation.

One OpenGL context and one MuJoCo render context per image size (reused across frames). RGB
and depth come from a *single* render pass (colour and depth buffers read together), which
halves the cost of an RGB-D frame compared with two ``mujoco.Renderer`` calls.

Backend: EGL (headless GPU or Mesa), falling back to OSMesa. ``MUJOCO_GL`` is set to ``egl``
when unset, but the backend module is imported directly, so this works even when ``mujoco``
was imported before this module.

Depth: MuJoCo's non-linear depth buffer is converted to metric z-depth (distance along the
optical axis). Background (the sky box and the far plane) becomes 0 (invalid).

Background: with ``sky=(top, bottom)`` colours the RGB-D renders leave MuJoCo's sky box out,
and with ``ground="name"`` its textured ground plane too; both are painted per pixel after
rasterisation (:mod:`vendemmia.world.background`), which on the software rasteriser saves
several milliseconds of a 640×480 frame. The painted ground's entry of the renderer's own
scene is shrunk to nothing after each scene update (the model is not touched); segmentation
renders draw the ground as usual.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from vendemmia.camera import CameraIntrinsics
from vendemmia.errors import ConfigurationError, InputError
from vendemmia.validation import FloatArray
from vendemmia.world.background import (
    PaintedGround,
    SkyGradient,
    expose_into,
    exposure_table,
    finish_rgbd_into,
)

# MuJoCo cameras look along their −z with y up; the optical frame looks along +z with y down.
MJ_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])

# Placeholders of the compiled pass's arguments when there is no sky or ground to paint.
_NO_COLOUR = np.zeros(3)
_NO_AXES = np.eye(3)
_NO_TEXTURE = np.zeros((1, 1, 3), dtype=np.uint8)
_NO_LIGHTS = np.zeros((0, 3))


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


class CameraRenderer:
    """Renders the model's cameras; one GL context per (width, height), created on demand."""

    def __init__(self, model: mujoco.MjModel, max_geom: int = 4000,
                 hidden_groups: tuple[int, ...] = (1,),
                 sky: tuple[ArrayLike, ArrayLike] | None = None,
                 ground: str | None = None, exposure: ArrayLike | None = None,
                 shadows: bool = False) -> None:
        """``sky``: (top, bottom) RGB in [0, 1] of the model's gradient sky box, to paint the
        sky instead of rendering it; ``ground``: the name of a textured plane geom to paint
        instead of rendering it (see the module docstring). None renders them.
        ``exposure``: (3,) per-channel gain of the colour images (None: 1);
        ``shadows``: draw the shadows of the model's lights that cast them."""
        self._exposure = None if exposure is None else exposure_table(exposure)
        self._shadows = bool(shadows)
        self._targets: dict[tuple[int, int], _Target] = {}  # first: close() must work
        self._model = model
        self._hidden = tuple(hidden_groups)
        self._sky = None if sky is None else SkyGradient.from_colors(sky[0], sky[1])
        self._ground = None if ground is None else PaintedGround.from_model(model, ground)
        self._ground_entry = 0  # its index in the scene, last time
        if self._ground is not None and int(model.geom_group[self._ground.geom]) in self._hidden:
            raise ConfigurationError(f"ground: geom {ground!r} is in a hidden group")
        self._scene = mujoco.MjvScene(model, maxgeom=max_geom)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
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
        if self._ground is not None and not segmentation:
            self._collapse_ground(self._ground.geom)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segmentation
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segmentation
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self._shadows and not segmentation
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = not segmentation and self._sky is None

    def _collapse_ground(self, geom: int) -> None:
        """Shrink the painted ground's entry of this renderer's scene to nothing, far below:
        the rasteriser then skips it (the model itself is left alone). The entry is looked
        for where it was last time first (a world geom: among the first)."""
        scene = self._scene
        n = scene.ngeom
        for i in (self._ground_entry, *range(n)):
            if i >= n:
                continue
            entry = scene.geoms[i]
            if entry.objtype == mujoco.mjtObj.mjOBJ_GEOM and entry.objid == geom:
                entry.size[:] = (1e-9, 1e-9, 1.0)
                entry.pos[:] = (0.0, 0.0, -1e9)
                self._ground_entry = i
                return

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
        k = CameraIntrinsics.from_fovy(width, height, float(self._model.cam_fovy[cam]))
        rotation = data.cam_xmat[cam].reshape(3, 3) @ MJ_TO_OPTICAL  # optical frame → world
        sky, ground = self._sky, self._ground
        if ground is None:
            light, towards, shine, shininess = _NO_COLOUR, _NO_LIGHTS, _NO_LIGHTS, 0.0
        else:
            light, towards, shine, shininess = ground.light(self._model, data, rotation[:, 2])
        rgb = np.empty((height, width, 3), dtype=np.uint8)
        z = np.empty((height, width), dtype=np.float32)
        near, far = self._znear, self._zfar
        # Background: the far plane and the sky box (drawn at ≈ 0.6–0.7 zfar; the scene itself
        # ends well before 0.5 zfar), i.e. buffer values beyond that of z = 0.5 zfar. The
        # conversion runs in float32, the buffer's own precision (≈ 0.1 mm at 3 m).
        finish_rgbd_into(
            target.rgb, target.depth, near, far, (far - 2.0 * near) / (far - near),
            k.fx, k.fy, k.cx, k.cy, rotation, np.asarray(data.cam_xpos[cam], dtype=np.float64),
            sky is not None, _NO_COLOUR if sky is None else sky.base,
            _NO_COLOUR if sky is None else sky.slope, ground is not None,
            _NO_COLOUR if ground is None else ground.origin,
            _NO_AXES if ground is None else ground.axes,
            _NO_COLOUR[:2] if ground is None else ground.half_size,
            _NO_COLOUR[:2] if ground is None else ground.repeat,
            _NO_TEXTURE if ground is None else ground.texture,
            light, towards, shine, shininess, rgb, z,
        )
        if self._exposure is not None:
            expose_into(rgb, self._exposure)
        return rgb, z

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

"""The world's cameras: RGB-D frames and the ground-truth segmentation of a view.

``SceneViews`` renders the scene of one ``VineyardSim`` build: ``render`` gives an RGB-D frame
(z-depth in m, with the seeded depth noise of ``world/depth_noise.py`` or clean), its
intrinsics and the camera's world pose; ``render_segmentation`` gives each pixel's geom, class
(``SEG_CLASS_NAMES``) and bunch index (evaluation only). The OpenGL context is made on the
first render and freed by ``close``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

from vendemmia.camera import RgbdFrame
from vendemmia.errors import InputError
from vendemmia.world import mjcf
from vendemmia.world.cameras import CameraRenderer
from vendemmia.world.depth_noise import DepthNoiseModel
from vendemmia.world.scenario import SceneSpec

if TYPE_CHECKING:
    from vendemmia.world.simulation import VineyardSim

CAMERAS = ("head_camera", "left_wrist_camera", "right_wrist_camera")
# Segmentation classes.
SEG_BACKGROUND = 0
SEG_BUNCH = 1
SEG_PEDUNCLE = 2
SEG_LEAF = 3
SEG_CANE = 4
SEG_STRUCTURE = 5
SEG_ROBOT = 6
SEG_CONTAINER = 7
SEG_GROUND = 8
SEG_CLASS_NAMES = ("background", "bunch", "peduncle", "leaf", "cane", "structure", "robot",
                   "container", "ground")


@dataclass(frozen=True)
class SegmentationFrame:
    """Ground-truth segmentation of a camera view (evaluation only).

    Attributes:
        geom: (H, W) int32 MuJoCo geom id per pixel, −1 = background.
        category: (H, W) uint8 class per pixel (``SEG_CLASS_NAMES``).
        instance: (H, W) int32 bunch index for bunch and peduncle pixels, −1 elsewhere.
        name: camera name.
    """

    geom: NDArray[np.int32]
    category: NDArray[np.uint8]
    instance: NDArray[np.int32]
    name: str

    def mask(self, category: int, instance: int | None = None) -> NDArray[np.bool_]:
        """Pixels of a class (and bunch index, if given)."""
        m = self.category == category
        if instance is not None:
            m &= self.instance == instance
        return m


def classify_geoms(model: mujoco.MjModel) -> tuple[NDArray[np.uint8], NDArray[np.int32]]:
    """Each geom's segmentation class and bunch index (−1: not a bunch's), from its name and
    group; one entry more than ``model.ngeom``, the last for the background (geom id −1)."""
    m = model
    cls = np.zeros(m.ngeom + 1, dtype=np.uint8)  # last entry: background (−1)
    inst = np.full(m.ngeom + 1, -1, dtype=np.int32)
    for g in range(m.ngeom):
        name = m.geom(g).name
        group = int(m.geom_group[g])
        if name.startswith("bunch"):
            idx = int(name[5:].split("_", 1)[0])
            inst[g] = idx
            cls[g] = SEG_PEDUNCLE if "_ped" in name else SEG_BUNCH
        elif name.startswith("leaf"):
            cls[g] = SEG_LEAF
        elif name.startswith(("cane", "wire")):
            cls[g] = SEG_CANE
        elif name.startswith("post"):
            cls[g] = SEG_STRUCTURE
        elif name.startswith(("crate", "stand")):
            cls[g] = SEG_CONTAINER
        elif name == "ground":
            cls[g] = SEG_GROUND
        elif group == mjcf.GROUP_ROBOT:
            cls[g] = SEG_ROBOT
        else:
            cls[g] = SEG_STRUCTURE
    return cls, inst


def check_size(width: int, height: int) -> tuple[int, int]:
    """``width`` × ``height`` (pixels) as ints, at most 640 × 480, else InputError."""
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
            raise InputError(name, f"must be a positive integer, got {value!r}")
    if width > 640 or height > 480:
        raise InputError("width", f"at most 640x480, got {width}x{height}")
    return int(width), int(height)


class SceneViews:
    """The cameras of one built scene (``model`` of ``spec``).

    Args:
        model: the scene's compiled model.
        spec: the scene it was built from (its look sets the lights and sky).
        shadows: whether the sun casts shadows (``WorldConfig.shadows``).
        depth_noise: the depth model ``render(noise=True)`` applies.
        depth_rng: the Generator of the depth noise (seeded from the scene).
    """

    def __init__(self, model: mujoco.MjModel, spec: SceneSpec, shadows: bool,
                 depth_noise: DepthNoiseModel, depth_rng: np.random.Generator) -> None:
        self._model = model
        self._spec = spec
        self._shadows = shadows
        self._depth_noise = depth_noise
        self._depth_rng = depth_rng
        self._renderer: CameraRenderer | None = None
        self._geom_class, self._geom_bunch = classify_geoms(model)

    def _get_renderer(self) -> CameraRenderer:
        if self._renderer is None:
            self._renderer = CameraRenderer(
                self._model, **mjcf.camera_settings(self._spec, self._shadows))
        return self._renderer

    def render(self, data: mujoco.MjData, camera: str, width: int, height: int,
               noise: bool) -> RgbdFrame:
        """An RGB-D frame of ``camera`` in the state ``data`` (see
        :meth:`VineyardSim.render`)."""
        width, height = check_size(width, height)
        renderer = self._get_renderer()
        cam = renderer.camera_id(camera)
        rgb, depth = renderer.render_rgbd(data, camera, width, height)
        if noise:
            depth = self._depth_noise.apply_rendered(
                depth, rgb, self._depth_rng, renderer.intrinsics(camera, width, height).fx)
        return RgbdFrame(
            rgb=rgb,
            depth=depth,
            intrinsics=renderer.intrinsics(camera, width, height),
            camera_to_world=renderer.camera_to_world(data, cam),
            name=camera,
            time=float(data.time),
        )

    def render_segmentation(self, data: mujoco.MjData, camera: str, width: int, height: int,
                            only: str | None) -> SegmentationFrame:
        """Ground-truth segmentation of ``camera`` in the state ``data`` (see
        :meth:`VineyardSim.render_segmentation`)."""
        width, height = check_size(width, height)
        groups = None
        if only is not None:
            if only != "peduncle":
                raise InputError("only", f"expected None or 'peduncle', got {only!r}")
            groups = (mjcf.GROUP_PEDUNCLE,)
        geom = self._get_renderer().render_segmentation(data, camera, width, height, groups)
        return SegmentationFrame(geom=geom, category=self._geom_class[geom],
                                 instance=self._geom_bunch[geom], name=camera)

    def close(self) -> None:
        """Free the rendering context (a later render makes a new one)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def peduncle_visibility(sim: VineyardSim, camera: str, bunch: int, width: int = 320,
                        height: int = 240) -> tuple[float, int]:
    """Fraction of bunch ``bunch``'s peduncle pixels visible from ``camera``, and the count of
    its pixels with nothing in front (0 pixels: out of view, fraction 0)."""
    full = sim.render_segmentation(camera, width, height)
    alone = sim.render_segmentation(camera, width, height, only="peduncle")
    total = int(alone.mask(SEG_PEDUNCLE, bunch).sum())
    if total == 0:
        return 0.0, 0
    seen = int(full.mask(SEG_PEDUNCLE, bunch).sum())
    return seen / total, total

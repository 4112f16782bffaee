"""Training data of the bunch network: real photos (COCO) and rendered views of the world.

Every sample is an RGB image with two target maps of its size, each uint8 with values 0
(no), 1 (yes) and :data:`IGNORE` (not supervised):

- *foreground*: the pixel is on a bunch;
- *core*: the pixel is in a bunch's inner part, where its distance to the bunch's outline is
  at least :data:`CORE_FRACTION` of the bunch's largest such distance (touching bunches get
  separate cores).

A photo whose bunch has a box but no mask (WGISD annotates masks on some images only) is
supervised in its box by an ellipse: the inner ellipse (:data:`BOX_FOREGROUND` of the box)
is foreground, the inner :data:`BOX_CORE` is core, the rest of the box is ignored; outside
every box the pixel is background.

The split of a COCO folder is fixed: the images sorted by the SHA-1 of their file name, the
first :data:`VALIDATION_FRACTION` are validation (:func:`split_images`), the next
:data:`CALIBRATION_FRACTION` of the rest calibration, the others train (:func:`fixed_split`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from vendemmia.errors import InputError

IGNORE = 255
CORE_FRACTION = 0.45
BOX_FOREGROUND = 0.6
BOX_CORE = 0.3
VALIDATION_FRACTION = 0.2
CALIBRATION_FRACTION = 0.12  # of the photos left after validation: 8 of 67


@dataclass(frozen=True)
class CocoImage:
    """One annotated photo of a COCO folder.

    Attributes:
        path: the image file.
        boxes: (N, 4) float64 boxes (x0, y0, x1, y1) in the image's pixels.
        polygons: per box, its polygons (lists of x, y pairs) or an empty list (no mask).
        has_masks: whether the image's bunches carry masks.
    """

    path: Path
    boxes: NDArray[np.float64]
    polygons: tuple[tuple[NDArray[np.float64], ...], ...]
    has_masks: bool

    @property
    def name(self) -> str:
        """The file name (the split's key)."""
        return self.path.name


def load_coco(folder: str | Path, annotations: str = "annotations.json") -> list[CocoImage]:
    """The images of a COCO folder (``annotations.json`` beside the images' paths)."""
    root = Path(folder)
    ann_path = root / annotations
    if not ann_path.is_file():
        raise InputError("real", f"{ann_path} not found (a COCO folder has {annotations})")
    try:
        coco = json.loads(ann_path.read_text())
        images = coco["images"]
        anns = coco["annotations"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise InputError("real", f"{ann_path} is not COCO JSON: {exc}") from exc
    by_image: dict[int, list[dict]] = {int(im["id"]): [] for im in images}
    for a in anns:
        if int(a["image_id"]) in by_image and not a.get("iscrowd", 0):
            by_image[int(a["image_id"])].append(a)
    out = []
    for im in images:
        path = root / im["file_name"]
        if not path.is_file():
            raise InputError("real", f"image {path} listed in {ann_path} not found")
        mine = by_image[int(im["id"])]
        boxes = np.array([[a["bbox"][0], a["bbox"][1], a["bbox"][0] + a["bbox"][2],
                           a["bbox"][1] + a["bbox"][3]] for a in mine], dtype=float)
        polys = []
        for a in mine:
            seg = a.get("segmentation")
            if isinstance(seg, list) and seg:
                polys.append(tuple(np.asarray(p, dtype=float).reshape(-1, 2) for p in seg
                                   if len(p) >= 6))
            else:
                polys.append(())
        has = bool(im.get("has_masks", any(polys)))
        out.append(CocoImage(path, boxes.reshape(-1, 4), tuple(polys), has))
    return out


def split_images(images: list[CocoImage], fraction: float = VALIDATION_FRACTION
                 ) -> tuple[list[CocoImage], list[CocoImage]]:
    """(train, validation): images sorted by the SHA-1 of their file name, the first
    ``round(fraction · N)`` (at least one) are validation."""
    order = sorted(images, key=lambda im: hashlib.sha1(im.name.encode()).hexdigest())
    n_val = max(1, round(fraction * len(order)))
    val = order[:n_val]
    names = {im.name for im in val}
    return [im for im in images if im.name not in names], [im for im in images
                                                            if im.name in names]


def fixed_split(images: list[CocoImage]) -> dict[str, list[CocoImage]]:
    """The photos' fixed three-way split: ``validation`` (:func:`split_images`), then
    ``calibration`` (the first :data:`CALIBRATION_FRACTION` of the rest in the same SHA-1
    order: the scores' calibration is fitted on them, the network never sees them) and
    ``train`` (the others)."""
    rest, validation = split_images(images)
    train, calibration = split_images(rest, CALIBRATION_FRACTION)
    return {"train": train, "calibration": calibration, "validation": validation}


def read_rgb(path: str | Path) -> NDArray[np.uint8]:
    """An image file as (H, W, 3) uint8 RGB."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError("image", f"cannot read {path}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def instance_masks(image: CocoImage, shape: tuple[int, int], scale: float = 1.0
                   ) -> list[NDArray[np.bool_] | None]:
    """Per box, its (H, W) bool mask from the polygons at ``scale`` (None without one)."""
    out: list[NDArray[np.bool_] | None] = []
    for polys in image.polygons:
        if not polys:
            out.append(None)
            continue
        m = np.zeros(shape, dtype=np.uint8)
        cv2.fillPoly(m, [np.round(p * scale).astype(np.int32) for p in polys], 1)
        out.append(m.astype(bool))
    return out


def solid(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """One instance mask closed and hole-filled (a rendered bunch is berries with gaps): a
    closing by a disc of ≈ 0.15 × the square root of its area (≥ 3 px)."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return mask.copy()
    k = max(3, int(0.15 * np.sqrt(mask.sum())) | 1)
    r0, r1 = max(rows[0] - k, 0), min(rows[-1] + k + 1, mask.shape[0])
    c0, c1 = max(cols[0] - k, 0), min(cols[-1] + k + 1, mask.shape[1])
    crop = mask[r0:r1, c0:c1].astype(np.uint8)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    closed = ndimage.binary_fill_holes(cv2.morphologyEx(crop, cv2.MORPH_CLOSE, kernel) > 0)
    out = np.zeros_like(mask, dtype=bool)
    out[r0:r1, c0:c1] = closed
    return out


def core_of(mask: NDArray[np.bool_], fraction: float = CORE_FRACTION) -> NDArray[np.bool_]:
    """The inner part of one instance mask (see module docstring), on the mask made solid
    (:func:`solid`) so that a bunch of separate berries has one core."""
    m = np.pad(solid(mask).astype(np.uint8), 1)
    d = cv2.distanceTransform(m, cv2.DIST_L2, 3)[1:-1, 1:-1]
    top = float(d.max())
    return d >= max(fraction * top, 1.0) if top > 0 else mask.copy()


def targets_from_masks(masks: list[NDArray[np.bool_]], shape: tuple[int, int]
                       ) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Foreground and core maps (uint8 0/1) of disjoint-or-not instance masks."""
    fg = np.zeros(shape, dtype=np.uint8)
    core = np.zeros(shape, dtype=np.uint8)
    count = np.zeros(shape, dtype=np.uint8)
    for m in masks:
        fg[m] = 1
        count[m] += 1
    for m in masks:
        # Pixels of another instance (an overlap) are never core.
        core[core_of(m) & ((count == 1) | ~fg.astype(bool)) & ~(fg.astype(bool) & ~m)] = 1
    return fg, core


def coco_targets(image: CocoImage, rgb: NDArray[np.uint8], scale: float
                 ) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Foreground and core maps of a photo resized by ``scale`` (``rgb`` already resized)."""
    shape = rgb.shape[:2]
    masks = instance_masks(image, shape, scale)
    fg, core = targets_from_masks([m for m in masks if m is not None], shape)
    h, w = shape
    for box, m in zip(image.boxes, masks, strict=True):
        if m is not None:
            continue
        x0, y0, x1, y1 = box * scale
        c0, r0 = max(int(np.floor(x0)), 0), max(int(np.floor(y0)), 0)
        c1, r1 = min(int(np.ceil(x1)), w - 1), min(int(np.ceil(y1)), h - 1)
        if c1 <= c0 or r1 <= r0:
            continue
        box_fg = fg[r0: r1 + 1, c0: c1 + 1]
        box_core = core[r0: r1 + 1, c0: c1 + 1]
        free = box_fg == 0
        box_fg[free] = IGNORE
        box_core[box_core == 0] = IGNORE
        centre = (round(0.5 * (x0 + x1)) - c0, round(0.5 * (y0 + y1)) - r0)
        for frac, target, value in ((BOX_FOREGROUND, box_fg, 1), (BOX_CORE, box_core, 1)):
            axes = (max(round(0.5 * frac * (x1 - x0)), 1), max(round(0.5 * frac * (y1 - y0)), 1))
            ell = np.zeros(target.shape, dtype=np.uint8)
            cv2.ellipse(ell, centre, axes, 0.0, 0.0, 360.0, 1, -1)
            target[(ell > 0) & ((target == IGNORE) | (target == 0))] = value
        # Where two boxes overlap, a core pixel of one may lie in the other's outline.
    return fg, core


@dataclass
class Sample:
    """One training image: (H, W, 3) uint8 RGB, its two (H, W) uint8 target maps and its
    bunches' boxes (N, 4) float64 (x0, y0, x1, y1) in its pixels, x1 and y1 exclusive."""

    rgb: NDArray[np.uint8]
    foreground: NDArray[np.uint8]
    core: NDArray[np.uint8]
    source: str
    boxes: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)))


def mask_boxes(masks: list[NDArray[np.bool_]]) -> NDArray[np.float64]:
    """(N, 4) boxes (x0, y0, x1, y1), x1 and y1 exclusive, of non-empty masks."""
    out = []
    for m in masks:
        rows = np.flatnonzero(m.any(axis=1))
        cols = np.flatnonzero(m.any(axis=0))
        if rows.size:
            out.append((cols[0], rows[0], cols[-1] + 1, rows[-1] + 1))
    return np.asarray(out, float).reshape(-1, 4)


def coco_samples(images: list[CocoImage], long_side: int = 768) -> list[Sample]:
    """Photos resized to ``long_side`` px (longest side) with their targets."""
    out = []
    for im in images:
        rgb = read_rgb(im.path)
        scale = long_side / max(rgb.shape[:2])
        rgb = cv2.resize(rgb, (round(rgb.shape[1] * scale), round(rgb.shape[0] * scale)),
                         interpolation=cv2.INTER_AREA)
        fg, core = coco_targets(im, rgb, scale)
        out.append(Sample(rgb, fg, core, "real", im.boxes * scale))
    return out


def rendered_sample(rgb: NDArray[np.uint8], category: NDArray[np.uint8],
                    instance: NDArray[np.int32], bunch_class: int = 1) -> Sample:
    """A rendered view with the world's segmentation as labels (bunch pixels by index)."""
    bunch = category == bunch_class
    masks = [bunch & (instance == i) for i in np.unique(instance[bunch])]
    masks = [m for m in masks if m.sum() >= 20]
    fg, core = targets_from_masks(masks, bunch.shape)
    for m in masks:
        # The gaps between a bunch's berries are not supervised as foreground or not.
        fg[solid(m) & (fg == 0)] = IGNORE
    fg[bunch] = 1  # slivers below 20 px stay foreground
    return Sample(np.ascontiguousarray(rgb), fg, core, "rendered", mask_boxes(masks))


def rendered_views(seeds: list[int], random_bunch: bool, progress=None):
    """``(frame, segmentation)`` pairs of the world's scenes for ``seeds`` (scenario
    ``SCENARIO_NAMES[seed % len(SCENARIO_NAMES)]``): the head view at the target bunch and a
    wrist view at a bunch's peduncle (``random_bunch``: a random bunch 0.25–0.45 m away,
    else the target at the evaluation's distance). Odd seeds are drawn with the vineyard's
    look and stereo depth (``WorldConfig.vineyard()``), even ones with the default look: both
    looks in the data."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from vendemmia.perception.evaluation import labelled_views
    from vendemmia.world import simulation
    from vendemmia.world.config import WorldConfig
    from vendemmia.world.scenario import SCENARIO_NAMES

    sims = (simulation.VineyardSim(), simulation.VineyardSim(WorldConfig.vineyard()))
    try:
        for s in seeds:
            sim = sims[s % 2]
            sim.reset(SCENARIO_NAMES[s % len(SCENARIO_NAMES)], s)
            gt = sim.ground_truth()
            if random_bunch:
                rng = np.random.default_rng(s)
                b = gt.bunches[int(rng.integers(len(gt.bunches)))]
                yield from labelled_views(sim, b, float(rng.uniform(0.25, 0.45)))
            else:
                yield from labelled_views(sim, gt.target_bunch)
            if progress is not None:
                progress()
    finally:
        for sim in sims:
            sim.close()


def render_samples(seeds: list[int], progress=None) -> list[Sample]:
    """Training samples of :func:`rendered_views` (a random bunch's wrist view)."""
    return [rendered_sample(frame.rgb, seg.category, seg.instance)
            for frame, seg in rendered_views(seeds, True, progress)]

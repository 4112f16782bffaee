"""Plain data types of the perception layer (frozen dataclasses, world frame unless noted).

A detector turns one :class:`~vendemmia.camera.RgbdFrame` into :class:`Detection` s (image
space: a mask and a calibrated score). Localisation turns them into :class:`BunchEstimate`,
:class:`PeduncleEstimate` and :class:`CutPoint` (world frame, with uncertainty). The pipeline
gathers one :class:`BunchPerception` per bunch into a :class:`PerceptionResult`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from vendemmia.camera import CameraIntrinsics
from vendemmia.errors import InputError
from vendemmia.validation import FloatArray, as_array, as_vector

BUNCH = "bunch"
PEDUNCLE = "peduncle"
KINDS = (BUNCH, PEDUNCLE)


def _check_score(value: float) -> float:
    score = float(value)
    if not 0.0 <= score <= 1.0:
        raise InputError("score", f"must be in [0, 1], got {value!r}")
    return score


def _check_mask(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    m = np.asarray(mask)
    if m.ndim != 2:
        raise InputError("mask", f"expected a 2-D boolean image, got shape {m.shape}")
    return m.astype(bool, copy=False)


@dataclass(frozen=True)
class Detection:
    """One detected instance in one image.

    Attributes:
        kind: ``"bunch"`` or ``"peduncle"``.
        mask: (H, W) bool instance mask (overlapping bunches are separate instances).
        score: calibrated probability in [0, 1] that the detection is right.
        bbox: (u0, v0, u1, v1) inclusive pixel bounds of the instance: the mask's, or for a
            detector that predicts boxes (the learned one) its box, which holds the mask
            (a bunch partly behind leaves has a box larger than its visible mask).
        parent: for a peduncle, the index (in the same detection list) of its bunch, or −1.
        features: the raw features the score was computed from (for calibration/debugging).
    """

    kind: str
    mask: NDArray[np.bool_]
    score: float
    bbox: tuple[int, int, int, int] = (0, 0, 0, 0)
    parent: int = -1
    features: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InputError("kind", f"expected one of {KINDS}, got {self.kind!r}")
        mask = _check_mask(self.mask)
        object.__setattr__(self, "mask", mask)
        object.__setattr__(self, "score", _check_score(self.score))
        if self.bbox == (0, 0, 0, 0) and mask.any():
            object.__setattr__(self, "bbox", mask_bbox(mask))

    @property
    def area(self) -> int:
        """Number of mask pixels."""
        return int(self.mask.sum())


InstanceMask = Detection  # the name used in the design notes


def mask_bbox(mask: NDArray[np.bool_]) -> tuple[int, int, int, int]:
    """Inclusive (u0, v0, u1, v1) bounds of a non-empty mask ((0, 0, −1, −1) if empty)."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return (0, 0, -1, -1)
    return (int(cols[0]), int(rows[0]), int(cols[-1]), int(rows[-1]))


class CutPointSource(Enum):
    """Which estimate a cut point comes from."""

    DEPTH = "depth"
    """The depth map over the peduncle pixels (robust line fit)."""
    GEOMETRIC = "geometric"
    """The peduncle's image line intersected with the bunch axis' depth."""
    FUSED = "fused"
    """Inverse-covariance fusion of the two (and of several views)."""


@dataclass(frozen=True)
class CutPoint:
    """Where to cut, with its uncertainty.

    Attributes:
        position: (3,) world point on the peduncle, near the cane it hangs from.
        covariance: (3, 3) world-frame covariance (m²).
        score: calibrated probability that the point is within 3 cm of the true cut point.
        source: the estimate it comes from.
    """

    position: FloatArray
    covariance: FloatArray
    score: float
    source: CutPointSource

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", as_vector("position", self.position, 3))
        cov = as_array("covariance", self.covariance, (3, 3))
        object.__setattr__(self, "covariance", 0.5 * (cov + cov.T))
        object.__setattr__(self, "score", _check_score(self.score))

    @property
    def sigma(self) -> float:
        """RMS 3-D uncertainty (m): sqrt(trace(covariance))."""
        return float(np.sqrt(max(float(np.trace(self.covariance)), 0.0)))


@dataclass(frozen=True)
class PeduncleEstimate:
    """A peduncle seen in one view.

    Attributes:
        top, bottom: (3,) world end points (top = the cane end).
        cut_point: the fused cut point; ``depth`` and ``geometric`` the two estimates (None
            when one could not be formed).
        score: calibrated detection score.
        mask: (H, W) bool pixels.
        pixels: number of mask pixels; ``valid_depth`` the fraction with a depth reading.
    """

    top: FloatArray
    bottom: FloatArray
    cut_point: CutPoint
    depth: CutPoint | None
    geometric: CutPoint | None
    score: float
    mask: NDArray[np.bool_]
    pixels: int = 0
    valid_depth: float = 0.0


@dataclass(frozen=True)
class BunchEstimate:
    """A bunch seen in one view (or fused over several).

    Attributes:
        centroid: (3,) world centroid of the bunch's visible surface pushed back to its axis.
        extent: (3,) world axis-aligned size (m) of the visible points.
        top: (3,) world point at the top of the bunch (where the peduncle joins).
        score: calibrated detection score.
        mask: (H, W) bool image mask in its view (None after fusion of several views).
        view: name of the camera (``"+"``-joined names after fusion).
        distance: m, camera to centroid.
        points: number of 3-D points it was computed from.
    """

    centroid: FloatArray
    extent: FloatArray
    top: FloatArray
    score: float
    mask: NDArray[np.bool_] | None
    view: str
    distance: float = 0.0
    points: int = 0


class BunchStatus(Enum):
    """The outcome for one bunch."""

    CUT_POINT = "cut_point"
    """A confident cut point is available: the robot can cut autonomously."""
    PEDUNCLE_PREDICTED = "peduncle_predicted"
    """The peduncle was not seen; ``predicted`` says where to look (a second, closer look)."""
    NO_CUT_POINT = "no_cut_point"
    """A close look did not find the peduncle either: no cut point (ask the operator)."""


@dataclass(frozen=True)
class PredictedPeduncle:
    """Where the peduncle of a bunch should be when it is not seen.

    Attributes:
        position: (3,) world estimate of the peduncle's middle.
        cut_point: (3,) world estimate of the cut point.
        covariance: (3, 3) covariance of ``cut_point`` (m²).
    """

    position: FloatArray
    cut_point: FloatArray
    covariance: FloatArray

    @property
    def sigma(self) -> float:
        """RMS 3-D uncertainty (m)."""
        return float(np.sqrt(max(float(np.trace(self.covariance)), 0.0)))


@dataclass(frozen=True)
class BunchPerception:
    """Everything known about one bunch.

    Attributes:
        bunch: the bunch estimate.
        status: see :class:`BunchStatus`.
        cut_point: the cut point (``CUT_POINT`` only).
        peduncle: the peduncle seen (if any, even below the score threshold).
        predicted: where the peduncle should be (always set; the look-at target when the
            peduncle is not seen).
        views: names of the cameras that saw the bunch.
        close_look: whether a view looked at the predicted peduncle from close range.
    """

    bunch: BunchEstimate
    status: BunchStatus
    cut_point: CutPoint | None
    peduncle: PeduncleEstimate | None
    predicted: PredictedPeduncle
    views: tuple[str, ...] = ()
    close_look: bool = False


@dataclass(frozen=True)
class ViewInfo:
    """The camera a result came from (to decide what a view could have seen)."""

    name: str
    intrinsics: CameraIntrinsics
    camera_to_world: FloatArray
    time: float = 0.0

    def sees(self, point: FloatArray, margin_px: float = 10.0) -> tuple[bool, float]:
        """Whether world ``point`` projects inside the image (z > 0), and its z-depth."""
        r = self.camera_to_world[:3, :3]
        p = (np.asarray(point, dtype=float) - self.camera_to_world[:3, 3]) @ r
        if p[2] <= 1e-6:
            return False, float(p[2])
        k = self.intrinsics
        u = k.fx * p[0] / p[2] + k.cx
        v = k.fy * p[1] / p[2] + k.cy
        inside = (margin_px <= u <= k.width - 1 - margin_px
                  and margin_px <= v <= k.height - 1 - margin_px)
        return bool(inside), float(p[2])


@dataclass(frozen=True)
class PerceptionResult:
    """The output of one perception call (one view, or several fused).

    Attributes:
        bunches: one entry per bunch, nearest first.
        detections: the raw detections (empty after fusion).
        views: the cameras involved.
        elapsed: seconds spent.
    """

    bunches: tuple[BunchPerception, ...]
    detections: tuple[Detection, ...] = ()
    views: tuple[ViewInfo, ...] = field(default_factory=tuple)
    elapsed: float = 0.0

    @property
    def cut_points(self) -> tuple[CutPoint, ...]:
        """The confident cut points."""
        return tuple(b.cut_point for b in self.bunches if b.cut_point is not None)

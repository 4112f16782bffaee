"""Perception: grape bunches and peduncles in RGB-D frames, the 3-D cut point, several views.

Paper Section II-C: detect bunches and peduncles (instance masks with calibrated scores,
kept at ≥ 0.9), localise them in the world from the camera pose, estimate the cut point twice
(depth over the peduncle pixels; a geometric estimate) and fuse, predict the peduncle when it
is not seen, and fuse the head and wrist views. Nothing here reads the simulator's
segmentation or ground truth (only :mod:`vendemmia.perception.evaluation` uses the world).

Public API: :class:`Perception` (``perceive(frame)``, ``fuse(results)``), the
:class:`Detector` protocol and its classical backend :class:`ColourDetector`, and the types.
"""

from vendemmia.perception.colour_detector import ColourDetector, ColourDetectorConfig
from vendemmia.perception.detector import Detector
from vendemmia.perception.pipeline import Perception
from vendemmia.perception.prior import predict_peduncle
from vendemmia.perception.types import (
    BunchEstimate,
    BunchPerception,
    BunchStatus,
    CutPoint,
    CutPointSource,
    Detection,
    InstanceMask,
    PeduncleEstimate,
    PerceptionResult,
    PredictedPeduncle,
    ViewInfo,
)

__all__ = [
    "BunchEstimate",
    "BunchPerception",
    "BunchStatus",
    "ColourDetector",
    "ColourDetectorConfig",
    "CutPoint",
    "CutPointSource",
    "Detection",
    "Detector",
    "InstanceMask",
    "PeduncleEstimate",
    "Perception",
    "PerceptionResult",
    "PredictedPeduncle",
    "ViewInfo",
    "predict_peduncle",
]

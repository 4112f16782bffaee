"""The detector interface: any object with detect(frame) plugs into the pipeline."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.camera import CameraIntrinsics, RgbdFrame
from vendemmia.errors import InputError
from vendemmia.perception import BunchStatus, ColourDetector, Detection, Detector, Perception
from vendemmia.perception.detector import check_detector


class _BoxDetector:
    """A stand-in for a learned backend: one bunch where the depth is near."""

    def detect(self, frame: RgbdFrame) -> list[Detection]:
        mask = (frame.depth > 0) & (frame.depth < 1.0)
        return [Detection("bunch", mask, 0.97)]


def _frame() -> RgbdFrame:
    k = CameraIntrinsics.from_fovy(160, 120, 42.5)
    depth = np.full((120, 160), 2.0, dtype=np.float32)
    depth[40:90, 60:100] = 0.7
    rgb = np.zeros((120, 160, 3), dtype=np.uint8)
    return RgbdFrame(rgb, depth, k, np.eye(4), "test")


def test_a_custom_detector_plugs_in() -> None:
    det = _BoxDetector()
    assert isinstance(det, Detector)
    result = Perception(detector=det).perceive(_frame())
    assert len(result.bunches) == 1
    bp = result.bunches[0]
    assert bp.status is BunchStatus.PEDUNCLE_PREDICTED
    assert bp.bunch.centroid[2] == pytest.approx(0.7 + 0.75 * bp.bunch.extent[0] / 2, abs=0.03)
    # The prediction is above the bunch's top, along the world's z (up).
    assert bp.predicted.position[2] > bp.bunch.top[2]


def test_classical_detector_is_a_detector() -> None:
    assert isinstance(ColourDetector(), Detector)
    # A flat black box is not a confident bunch (no berry texture).
    assert all(d.score < 0.9 for d in ColourDetector().detect(_frame()))
    with pytest.raises(InputError):
        check_detector(42)
    with pytest.raises(InputError) as e:
        ColourDetector().detect(np.zeros((4, 4)))
    assert e.value.field == "frame"

"""The perception types validate their inputs."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.camera import CameraIntrinsics
from vendemmia.errors import InputError
from vendemmia.perception.types import CutPoint, CutPointSource, Detection, ViewInfo, mask_bbox


def test_detection_validates_kind_score_and_mask() -> None:
    mask = np.zeros((4, 5), dtype=bool)
    mask[1:3, 2:4] = True
    d = Detection("bunch", mask, 0.5)
    assert d.bbox == (2, 1, 3, 2) == mask_bbox(mask)
    assert d.area == 4
    with pytest.raises(InputError) as e:
        Detection("leaf", mask, 0.5)
    assert e.value.field == "kind"
    with pytest.raises(InputError) as e:
        Detection("bunch", mask, 1.5)
    assert e.value.field == "score"
    with pytest.raises(InputError) as e:
        Detection("bunch", np.zeros(4, dtype=bool), 0.5)
    assert e.value.field == "mask"


def test_cut_point_validates() -> None:
    c = CutPoint([1, 2, 3], np.eye(3) * 1e-4, 0.95, CutPointSource.FUSED)
    assert c.sigma == pytest.approx(np.sqrt(3e-4))
    with pytest.raises(InputError):
        CutPoint([1, 2], np.eye(3), 0.9, CutPointSource.DEPTH)
    with pytest.raises(InputError):
        CutPoint([1, 2, np.nan], np.eye(3), 0.9, CutPointSource.DEPTH)


def test_view_info_sees() -> None:
    k = CameraIntrinsics.from_fovy(640, 480, 42.5)
    v = ViewInfo("cam", k, np.eye(4))
    assert v.sees(np.array([0.0, 0.0, 1.0]))[0]
    assert not v.sees(np.array([0.0, 0.0, -1.0]))[0]
    assert not v.sees(np.array([5.0, 0.0, 1.0]))[0]

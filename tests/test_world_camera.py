"""Camera intrinsics and RGB-D frames (vendemmia.camera)."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.camera import CameraIntrinsics, RgbdFrame
from vendemmia.errors import InputError


def test_from_fovy_and_projection_round_trip() -> None:
    k = CameraIntrinsics.from_fovy(640, 480, 42.5)
    assert k.fy == pytest.approx(617.0, abs=1.0) and k.fovy_deg == pytest.approx(42.5)
    p = np.array([[0.1, -0.05, 0.8], [0.0, 0.0, 2.0]])
    uv = k.project(p)
    np.testing.assert_allclose(uv[1], [k.cx, k.cy])
    back = k.back_project(uv[:, 0], uv[:, 1], p[:, 2])
    np.testing.assert_allclose(back, p, atol=1e-12)
    half = k.scaled(320, 240)
    assert half.fx == pytest.approx(k.fx / 2) and half.cx == pytest.approx(159.5)


def test_frame_world_points() -> None:
    k = CameraIntrinsics.from_fovy(4, 3, 60.0)
    pose = np.eye(4)
    pose[:3, 3] = [1.0, 2.0, 3.0]
    depth = np.zeros((3, 4), dtype=np.float32)
    depth[1, 2] = 2.0
    f = RgbdFrame(np.zeros((3, 4, 3), np.uint8), depth, k, pose, "c", 0.5)
    pts = f.points_world()
    assert pts.shape == (1, 3)
    np.testing.assert_allclose(f.world_to_pixel(pts)[0], [2.0, 1.0], atol=1e-9)


def test_validation() -> None:
    with pytest.raises(InputError, match="width"):
        CameraIntrinsics(0, 480, 600.0, 600.0, 320.0, 240.0)
    with pytest.raises(InputError, match="fx"):
        CameraIntrinsics(640, 480, -1.0, 600.0, 320.0, 240.0)
    k = CameraIntrinsics.from_fovy(4, 3, 60.0)
    with pytest.raises(InputError, match="rgb"):
        RgbdFrame(np.zeros((3, 4), np.uint8), np.zeros((3, 4)), k)
    with pytest.raises(InputError, match="depth"):
        RgbdFrame(np.zeros((3, 4, 3), np.uint8), np.full((3, 4), np.nan), k)
    with pytest.raises(InputError, match="camera_to_world"):
        RgbdFrame(np.zeros((3, 4, 3), np.uint8), np.zeros((3, 4)), k, 2 * np.eye(4))

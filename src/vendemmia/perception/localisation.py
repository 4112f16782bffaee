"""From image masks to world-frame estimates: bunch centroid/extent and the cut point.

Bunch: the valid depth pixels of its mask are back-projected to the world; far outliers
(flying pixels, background seen between berries) are dropped around the median depth; the
visible surface lies in front of the bunch's axis, so the centroid is the surface points'
mean pushed back along the viewing ray by ``AXIS_OFFSET`` × the half-width.

Peduncle: its pixels give an image line (a Huber fit, oriented with world "up" as seen in
the image), whose top end is the junction with the cane (:func:`cane_crossing`: the cane is a
straight line crossing the peduncle's). The cut point is on the peduncle ``CUT_BELOW_TOP``
below that end. It is estimated twice:

- *depth*: the peduncle's valid depth pixels, a 3-D line fit by PCA with iterative rejection
  of outliers (holes and flying pixels are common on a thin structure); the top end's ray
  meets that line; its uncertainty from the residuals and the number of inliers;
- *geometric*: the top end's ray meets the plane of the bunch's axis (the bunch's top band's
  depth pushed back by ``TOP_AXIS_OFFSET`` × its half-width), which does not need any depth on
  the peduncle itself; its uncertainty from the bunch's width;

and the two are fused by inverse covariance (:func:`fuse_gaussians`). Along the viewing ray
the two differ; across it both are tied to the same pixel, so fusing mostly refines depth.

The image lines themselves (the peduncle's line fit, the cane crossing, the trimming, pixel
boxes) are in :mod:`vendemmia.perception.image_lines`, re-exported here.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from vendemmia.camera import RgbdFrame
from vendemmia.errors import InputError
from vendemmia.perception.image_lines import (
    CANE_HALF_WIDTH,
    CANE_REACH,
    PEDUNCLE_RADIUS,
    CaneCrossing,
    PeduncleLine,
    cane_crossing,
    mask_pixels,
    peduncle_line,
    peduncle_line_pixels,
    pixel_box,
    trim_line,
    woody_mask,
)
from vendemmia.perception.types import BunchEstimate, CutPoint, CutPointSource
from vendemmia.validation import FloatArray

__all__ = [
    "AXIS_OFFSET",
    "CANE_HALF_WIDTH",
    "CANE_REACH",
    "CUT_BELOW_TOP",
    "MAX_POINTS",
    "PEDUNCLE_RADIUS",
    "PIXEL_SIGMA",
    "TOP_AXIS_OFFSET",
    "TOP_BAND",
    "TOP_SIGMA",
    "BunchGeometry",
    "CaneCrossing",
    "PeduncleLine",
    "bunch_geometry",
    "cane_crossing",
    "depth_cut_point",
    "fuse_cut_points",
    "fuse_gaussians",
    "geometric_cut_point",
    "image_up",
    "mask_pixels",
    "peduncle_line",
    "peduncle_line_pixels",
    "pixel_box",
    "trim_line",
    "woody_mask",
    "world_points",
]

AXIS_OFFSET = 0.75       # visible surface → axis, in half-widths (mean of √(1 − x²) ≈ π/4)
TOP_AXIS_OFFSET = 0.35   # same at the top band, where the berries around the rachis are fewer
CUT_BELOW_TOP = 0.015    # m below the peduncle's top end (where the cane holds it)
TOP_BAND = 0.05          # m: the top band of a bunch used for the axis depth
MAX_POINTS = 3000       # points kept for a bunch's statistics
PIXEL_SIGMA = 1.5        # px: localisation error of the peduncle's top end in the image
TOP_SIGMA = 0.004        # m: along-peduncle error of the top end (the cane crossing)


def world_points(frame: RgbdFrame, mask: NDArray[np.bool_], step: int = 1,
                 bbox: tuple[int, int, int, int] | None = None
                 ) -> tuple[FloatArray, FloatArray]:
    """World points (N, 3) and camera-frame points (N, 3) of the mask's valid pixels
    (every ``step``-th row and column; ``bbox`` (u0, v0, u1, v1) bounds the mask)."""
    m = np.asarray(mask, dtype=bool)
    if m.shape != frame.depth.shape:
        raise InputError("mask", f"expected shape {frame.depth.shape}, got {m.shape}")
    v, u = mask_pixels(m, bbox)
    if step > 1:
        keep = (v % step == 0) & (u % step == 0)
        v, u = v[keep], u[keep]
    z = frame.depth[v, u]
    ok = z > 0.0
    v, u, z = v[ok], u[ok], z[ok]
    pc = frame.intrinsics.back_project(u, v, z)
    r, t = frame.camera_to_world[:3, :3], frame.camera_to_world[:3, 3]
    return pc @ r.T + t, pc


def _robust_depth_inliers(z: FloatArray, window: float) -> NDArray[np.bool_]:
    med = float(np.median(z))
    return np.abs(z - med) <= window


@dataclass(frozen=True)
class BunchGeometry:
    """The bunch's geometry needed by the cut-point estimates (camera and world frame)."""

    estimate: BunchEstimate
    half_width: float          # m, horizontal half-width of the visible points
    axis_depth_top: float      # m, camera z of the bunch's axis at its top band
    top_pixel: FloatArray      # (2,) image point of the bunch's top


_GEOMETRY_CACHE: dict[tuple, tuple[RgbdFrame, NDArray[np.bool_], BunchGeometry | None]] = {}
_CACHE_SIZE = 16


def bunch_geometry(frame: RgbdFrame, mask: NDArray[np.bool_], score: float,
                   step: int = 2, bbox: tuple[int, int, int, int] | None = None
                   ) -> BunchGeometry | None:
    """The bunch estimate of ``mask`` (None when it has fewer than 10 depth points).

    The detector and the pipeline both need it for the same mask: the last few results are
    kept (keyed by the frame and mask objects, which the cache holds alive, so their ids are
    not reused) and only the score is replaced.
    """
    key = (id(frame), id(mask), int(step), None if bbox is None else tuple(bbox))
    hit = _GEOMETRY_CACHE.get(key)
    if hit is not None and hit[0] is frame and hit[1] is mask:
        geo = hit[2]
    else:
        geo = _bunch_geometry(frame, mask, step, bbox)
        if len(_GEOMETRY_CACHE) >= _CACHE_SIZE:
            _GEOMETRY_CACHE.pop(next(iter(_GEOMETRY_CACHE)))
        _GEOMETRY_CACHE[key] = (frame, mask, geo)
    if geo is None:
        return None
    return replace(geo, estimate=replace(geo.estimate, score=float(score)))


def _bunch_geometry(frame: RgbdFrame, mask: NDArray[np.bool_], step: int,
                    bbox: tuple[int, int, int, int] | None) -> BunchGeometry | None:
    score = 0.0
    pw, pc = world_points(frame, mask, step, bbox)
    if len(pw) < 10:
        return None
    keep = _robust_depth_inliers(pc[:, 2], 0.15)
    pw, pc = pw[keep], pc[keep]
    if len(pw) < 10:
        return None
    n_points = len(pw)
    if n_points > MAX_POINTS:  # a close view: statistics from a regular subsample
        k = -(-n_points // MAX_POINTS)
        pw, pc = pw[::k], pc[::k]
    cam = frame.position
    lo, hi = np.percentile(pw, [3, 97], axis=0)
    extent = hi - lo
    # Horizontal half-width across the line of sight.
    ray = pw.mean(axis=0) - cam
    ray_h = np.array([ray[0], ray[1], 0.0])
    nh = float(np.linalg.norm(ray_h))
    side = np.array([-ray_h[1], ray_h[0], 0.0]) / nh if nh > 1e-9 else np.array([0, 1.0, 0])
    lateral = pw @ side
    lat_lo, lat_hi = np.percentile(lateral, [3, 97])
    half_width = float(np.clip(0.5 * (lat_hi - lat_lo), 0.015, 0.12))
    surface = pw.mean(axis=0)
    direction = surface - cam
    dist = float(np.linalg.norm(direction))
    centroid = surface + direction / max(dist, 1e-9) * AXIS_OFFSET * half_width
    ztop = float(np.percentile(pw[:, 2], 98))
    band = pw[:, 2] >= ztop - TOP_BAND
    top_xy = np.median(pw[band], axis=0)
    top_dir = top_xy - cam
    top_dir /= max(float(np.linalg.norm(top_dir)), 1e-9)
    top = top_xy + top_dir * AXIS_OFFSET * half_width
    top[2] = ztop
    # Pushing the surface back horizontally by AXIS_OFFSET · half-width, seen in camera z.
    horizontal = np.array([top_dir[0], top_dir[1], 0.0])
    horizontal /= max(float(np.linalg.norm(horizontal)), 1e-9)
    axis_depth_top = float(np.median(pc[band, 2])) + TOP_AXIS_OFFSET * half_width * abs(
        float(frame.camera_to_world[:3, 2] @ horizontal))
    try:
        top_pixel = frame.world_to_pixel(top[None])[0]
    except InputError:
        top_pixel = np.array([np.nan, np.nan])
    est = BunchEstimate(centroid=centroid, extent=extent, top=top, score=float(score),
                        mask=np.asarray(mask, dtype=bool), view=frame.name,
                        distance=float(np.linalg.norm(centroid - cam)), points=n_points)
    return BunchGeometry(est, half_width, axis_depth_top, top_pixel)


def image_up(frame: RgbdFrame, point: FloatArray) -> FloatArray:
    """Unit image direction (du, dv) of world +z at world ``point``."""
    p = np.asarray(point, dtype=float)
    try:
        uv = frame.world_to_pixel(np.stack([p, p + np.array([0.0, 0.0, 0.02])]))
    except InputError:
        return np.array([0.0, -1.0])
    d = uv[1] - uv[0]
    n = float(np.linalg.norm(d))
    return d / n if n > 1e-9 else np.array([0.0, -1.0])


def _ray(frame: RgbdFrame, uv: FloatArray) -> FloatArray:
    k = frame.intrinsics
    ray = np.array([(uv[0] - k.cx) / k.fx, (uv[1] - k.cy) / k.fy, 1.0])
    return ray  # camera frame, z = 1


def _camera_cov(frame: RgbdFrame, z: float, sigma_z: float, ray: FloatArray,
                extra: float) -> FloatArray:
    """World covariance: ``sigma_z`` along the viewing ray, pixel-sized across it, plus an
    isotropic ``extra`` (m)."""
    k = frame.intrinsics
    lat = PIXEL_SIGMA * z / k.fx
    rn = ray / np.linalg.norm(ray)
    along = np.outer(rn, rn)
    cov_c = lat**2 * (np.eye(3) - along) + (sigma_z**2) * along + extra**2 * np.eye(3)
    r = frame.camera_to_world[:3, :3]
    return r @ cov_c @ r.T




def _principal_axis(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and unit direction of the best-fitting 3-D line through ``points`` (N, 3)."""
    mean = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - mean, full_matrices=False)
    return mean, vt[0]

def depth_cut_point(frame: RgbdFrame, line: PeduncleLine, score: float
                    ) -> tuple[CutPoint | None, float]:
    """Cut point from the depth over the peduncle pixels, and the fraction of its pixels with
    a depth reading (None if too few are valid)."""
    v, u = line.pixels[:, 0], line.pixels[:, 1]
    z = frame.depth[v, u].astype(np.float64)
    ok = z > 0.0
    valid = float(ok.mean()) if len(z) else 0.0
    if ok.sum() < 8:
        return None, valid
    pc = frame.intrinsics.back_project(u[ok], v[ok], z[ok])
    inl = _robust_depth_inliers(pc[:, 2], 0.05)
    for _ in range(3):
        if inl.sum() < 6:
            return None, valid
        mean, axis = _principal_axis(pc[inl])
        rel = pc - mean
        dist = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
        mad = float(np.median(dist[inl])) * 1.4826 + 1e-4
        inl = dist <= max(3.0 * mad, 0.003)
    p = pc[inl]
    mean, axis = _principal_axis(p)
    rel = p - mean
    resid = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    # Closest point on the 3-D line to the top end's ray.
    ray = _ray(frame, line.top)
    rn = ray / np.linalg.norm(ray)
    w0 = -mean
    a, b, c = rn @ rn, rn @ axis, axis @ axis
    dd, e = rn @ w0, axis @ w0
    den = a * c - b * b
    if abs(den) < 1e-9:
        return None, valid
    t_line = (a * e - b * dd) / den
    top_c = mean + t_line * axis
    r = frame.camera_to_world[:3, :3]
    axis_w = r @ axis
    if axis_w[2] > 0.0:
        axis_w = -axis_w
    top_w = r @ top_c + frame.camera_to_world[:3, 3]
    cut = top_w + CUT_BELOW_TOP * axis_w
    n = int(inl.sum())
    sigma_z = float(np.sqrt((np.std(resid) + 0.002) ** 2 * 4.0 / n + 0.003**2))
    cov = _camera_cov(frame, float(top_c[2]), sigma_z, ray, TOP_SIGMA)
    return CutPoint(cut, cov, score, CutPointSource.DEPTH), valid


def geometric_cut_point(frame: RgbdFrame, line: PeduncleLine, bunch: BunchGeometry,
                        score: float) -> CutPoint | None:
    """Cut point from the top end's ray and the depth of the bunch's axis."""
    z = bunch.axis_depth_top
    if not np.isfinite(z) or z <= 0.0:
        return None
    ray = _ray(frame, line.top)
    top_c = ray * z
    bottom_c = _ray(frame, line.bottom) * z
    r = frame.camera_to_world[:3, :3]
    t = frame.camera_to_world[:3, 3]
    top_w = r @ top_c + t
    down = r @ (bottom_c - top_c)
    n = float(np.linalg.norm(down))
    down = down / n if n > 1e-9 else np.array([0.0, 0.0, -1.0])
    cut = top_w + CUT_BELOW_TOP * down
    sigma_z = 0.4 * bunch.half_width + 0.004
    cov = _camera_cov(frame, z, sigma_z, ray, TOP_SIGMA)
    return CutPoint(cut, cov, score, CutPointSource.GEOMETRIC)


def fuse_gaussians(items: list[tuple[FloatArray, FloatArray]]) -> tuple[FloatArray, FloatArray]:
    """Inverse-covariance fusion of (position, covariance) pairs."""
    if not items:
        raise InputError("items", "nothing to fuse")
    info = np.zeros((3, 3))
    vec = np.zeros(3)
    for p, c in items:
        ci = np.linalg.inv(c + 1e-12 * np.eye(3))
        info += ci
        vec += ci @ p
    cov = np.linalg.inv(info)
    return cov @ vec, cov


def fuse_cut_points(points: list[CutPoint], score: float | None = None) -> CutPoint:
    """Fuse cut points (inverse covariance); the score is the highest unless given."""
    if len(points) == 1 and score is None:
        return points[0]
    pos, cov = fuse_gaussians([(c.position, c.covariance) for c in points])
    s = max(c.score for c in points) if score is None else score
    return CutPoint(pos, cov, s, CutPointSource.FUSED)

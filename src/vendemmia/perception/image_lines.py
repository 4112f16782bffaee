"""Peduncle lines in the image (pixels): the line fitted to a peduncle's pixels, the cane it
hangs from crossing it, the line trimmed at that crossing, and pixel boxes.

Image coordinates: u to the right, v down (px); a line's direction points from its bottom end
to its top (cane) end. ``perception/localisation.py`` turns these lines into world-frame cut
points (and re-exports every name here).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from vendemmia.camera import RgbdFrame
from vendemmia.validation import FloatArray


def mask_pixels(mask: NDArray[np.bool_], bbox: tuple[int, int, int, int] | None
                ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(v, u) of a mask's pixels, searched only inside ``bbox`` when given."""
    if bbox is None or bbox[2] < bbox[0]:
        return np.nonzero(mask)
    u0, v0, u1, v1 = bbox
    v, u = np.nonzero(mask[v0: v1 + 1, u0: u1 + 1])
    return v + v0, u + u0


def pixel_box(
    uv: np.ndarray, shape: tuple[int, ...], min_size: int
) -> tuple[int, int, int, int] | None:
    """Integer pixel box (u0, v0, u1, v1), inclusive, enclosing points ``uv`` (N, 2) and
    clipped to an image of ``shape`` (H, W); None if narrower than ``min_size`` pixels."""
    h, w = shape[0], shape[1]
    u0 = int(np.clip(np.floor(uv[:, 0].min()), 0, w - 1))
    u1 = int(np.clip(np.ceil(uv[:, 0].max()), 0, w - 1))
    v0 = int(np.clip(np.floor(uv[:, 1].min()), 0, h - 1))
    v1 = int(np.clip(np.ceil(uv[:, 1].max()), 0, h - 1))
    if u1 - u0 < min_size or v1 - v0 < min_size:
        return None
    return u0, v0, u1, v1


@dataclass(frozen=True)
class PeduncleLine:
    """A peduncle's image line: its top (cane) end, its bottom end, and its shape."""

    top: FloatArray          # (2,) u, v of the top end
    bottom: FloatArray       # (2,) u, v of the bottom end
    direction: FloatArray    # (2,) unit, from bottom to top
    length_px: float
    width_px: float
    pixels: NDArray[np.intp]  # (N, 2) v, u of the pixels kept (near the line)


def peduncle_line(mask: NDArray[np.bool_], up: FloatArray, max_gap_px: float = 4.0,
                  bbox: tuple[int, int, int, int] | None = None) -> PeduncleLine | None:
    """:func:`peduncle_line_pixels` of a mask's pixels (inside ``bbox`` if given)."""
    v, u = mask_pixels(np.asarray(mask, dtype=bool), bbox)
    return peduncle_line_pixels(u, v, up, max_gap_px)


def peduncle_line_pixels(u: NDArray[np.intp], v: NDArray[np.intp], up: FloatArray,
                         max_gap_px: float = 4.0) -> PeduncleLine | None:
    """Fit the peduncle's line to its pixels; ``up`` is world up in the image.

    The pixels far from a Huber line fit are dropped; the line is then walked from the
    bottom end up, slice by slice, and stops at a gap longer than ``max_gap_px`` or where the
    slice gets much wider than the peduncle (a cane crossing).
    """
    if len(u) < 6:
        return None
    pts = np.column_stack([u, v]).astype(np.float32)
    line = cv2.fitLine(pts, cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
    d = np.array([line[0], line[1]], dtype=float)
    if d @ up < 0.0:
        d = -d
    c = np.array([line[2], line[3]], dtype=float)
    rel = pts - c
    along = rel @ d
    across = rel @ np.array([-d[1], d[0]])
    # Width from the central half of the pixels.
    a_lo, a_hi = np.percentile(along, (10, 90))
    central = (along >= a_lo) & (along <= a_hi)
    span = max(float(a_hi - a_lo), 1.0)
    width = float(np.clip(central.sum() / span, 1.0, 60.0))
    near = np.abs(across) <= max(1.5, 0.8 * width)
    if near.sum() < 6:
        return None
    along, across = along[near], across[near]
    keep_idx = np.flatnonzero(near)
    # Slice walk from the bottom up.
    a0 = int(np.floor(along.min()))
    bins = np.floor(along - a0).astype(np.int64)
    counts = np.bincount(bins)
    all_bins = np.floor(rel @ d - a0).astype(np.int64)
    inside = (all_bins >= 0) & (all_bins < len(counts))
    full = np.bincount(all_bins[inside], minlength=len(counts))
    # Runs of occupied slices, split at gaps longer than max_gap_px and at wide slices; the
    # run with the most pixels is the peduncle.
    runs: list[tuple[int, int, int]] = []
    start, last, gap, total = -1, -1, 0, 0
    for i in range(len(counts)):
        wide = full[i] > 2.5 * width + 2 and counts[i] > 0 and start >= 0 and i - start > 3
        if counts[i] > 0 and not wide:
            if start < 0:
                start, total = i, 0
            last, gap = i, 0
            total += int(counts[i])
        elif start >= 0:
            gap += 1
            if gap > max_gap_px or wide:
                runs.append((total, start, last))
                start, gap = -1, 0
    if start >= 0:
        runs.append((total, start, last))
    if not runs:
        return None
    _, lo_bin, top_bin = max(runs)
    sel = (bins >= lo_bin) & (bins <= top_bin)
    if sel.sum() < 6:
        return None
    along = along[sel]
    top = c + d * float(along.max())
    bottom = c + d * float(along.min())
    kept = keep_idx[sel]
    return PeduncleLine(top, bottom, d, float(along.max() - along.min()) + 1.0, width,
                        np.column_stack([v[kept], u[kept]]))


# ---------------------------------------------------------------------------- cane junction

CANE_REACH = 0.05        # m: how far from the peduncle's line the cane is searched
CANE_HALF_WIDTH = 0.006  # m: inlier distance of a cane pixel from the cane's centre line
PEDUNCLE_RADIUS = 0.0037  # m: the peduncle's rounded top end rises this far above the cane


@dataclass(frozen=True)
class CaneCrossing:
    """Where a cane-like line crosses a peduncle's image line.

    Attributes:
        along: px from the line's bottom end, along its direction, of the crossing.
        inliers: woody pixels on the cane's line.
        spread: px, spread of the inliers along the cane (a long cane, not a blob).
        both_sides: whether the cane's pixels lie on both sides of the peduncle.
        band_top: px along the line where the cane's band stops covering the peduncle.
        column_top: px along the line of the top of a column of wood pixels going on (≥ 1 cm)
            above the cane's band, or None: the peduncle's own top end above the crossing.
        column_pixels: (N, 2) v, u of that column's pixels (None without a column).
        sine: |sin| of the angle between the cane and the peduncle in the image: a steep cane
            (small sine) makes the crossing's height sensitive to any sideways offset.
    """

    along: float
    inliers: int
    spread: float
    both_sides: bool
    band_top: float = 0.0
    column_top: float | None = None
    column_pixels: NDArray[np.intp] | None = None
    sine: float = 1.0


def woody_mask(rgb: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Pixels coloured like wood (canes, peduncles): dark yellow-brown, neither sky, leaf nor
    soil."""
    f = rgb.astype(np.float32) * np.float32(1.0 / 255.0)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    s = r + g + b + np.float32(0.03)
    vmax = np.maximum(np.maximum(r, g), b)
    return ((b < 0.21 * s) & (g >= 0.5 * r) & (g <= 1.02 * r + 0.01) & (vmax < 0.55)
            & (vmax > 0.03))


def cane_crossing(frame: RgbdFrame, line: PeduncleLine, z: float,
                  exclude: NDArray[np.bool_] | None = None, exclude_step: int = 2,
                  rng_seed: int = 0) -> CaneCrossing | None:
    """The cane the peduncle ``line`` hangs from, as a line crossing it (RANSAC on the woody
    pixels off the peduncle's column, at a depth near ``z`` or without depth).

    ``exclude`` (a mask at 1/``exclude_step`` resolution, e.g. the bunch pixels) is left out.
    None when no cane-like line (long enough, not parallel to the peduncle) crosses it.
    """
    k = frame.intrinsics
    m_per_px = max(z, 0.05) / k.fx
    d = line.direction
    side = np.array([-d[1], d[0]])
    b = line.bottom
    a_top = float((line.top - b) @ d)
    a_hi = a_top + 0.03 / m_per_px
    reach = CANE_REACH / m_per_px
    corners = np.array([b + d * a + side * s for a in (0.0, a_hi) for s in (-reach, reach)])
    box = pixel_box(corners, frame.depth.shape, 3)
    if box is None:
        return None
    u0, v0, u1, v1 = box
    rgb = frame.rgb[v0: v1 + 1, u0: u1 + 1]
    dep = frame.depth[v0: v1 + 1, u0: u1 + 1]
    wood = woody_mask(rgb) & ((dep == 0) | ((dep > z - 0.1) & (dep < z + 0.08)))
    vv, uu = np.nonzero(wood)
    vv, uu = vv + v0, uu + u0
    if exclude is not None and len(vv):
        ev = np.minimum(vv // exclude_step, exclude.shape[0] - 1)
        eu = np.minimum(uu // exclude_step, exclude.shape[1] - 1)
        keep = ~exclude[ev, eu]
        vv, uu = vv[keep], uu[keep]
    if len(vv) < 10:
        return None
    rel = np.column_stack([uu, vv]) - b
    al, ac = rel @ d, rel @ side
    col = max(0.5 * line.width_px, 1.0) + max(2.5, 0.003 / m_per_px)
    off = (al >= 0.01 / m_per_px) & (al <= a_hi) & (np.abs(ac) > col) & (np.abs(ac) <= reach)
    pts = np.column_stack([al[off], ac[off]])
    tol = max(CANE_HALF_WIDTH / m_per_px, 1.5)
    min_len = 0.02 / m_per_px
    if len(pts) < max(10, int(0.3 * min_len * tol)):
        return None
    rng = np.random.default_rng(rng_seed)
    n = len(pts)
    sub = pts if n <= 600 else pts[rng.choice(n, 600, replace=False)]
    i, j = rng.integers(len(sub), size=(2, 150))
    e = sub[j] - sub[i]
    ln = np.hypot(e[:, 0], e[:, 1])
    e = e / np.maximum(ln, 1e-9)[:, None]
    good = (ln >= 0.3 * min_len) & (np.abs(e[:, 1]) >= 0.25)  # not parallel to the peduncle
    if not good.any():
        return None
    p0s, es = sub[i[good]], e[good]
    normals = np.column_stack([-es[:, 1], es[:, 0]])
    dist = np.abs(sub @ normals.T - np.sum(p0s * normals, axis=1))
    k = int(np.argmax((dist <= tol).sum(axis=0)))
    best = (p0s[k], es[k])
    p0, e = best
    inl = np.abs((pts - p0) @ np.array([-e[1], e[0]])) <= tol
    q = pts[inl]
    mean = q.mean(axis=0)
    _, _, vt = np.linalg.svd(q - mean, full_matrices=False)
    e = vt[0]
    if abs(e[1]) < 0.25:
        return None
    t = (q - mean) @ e
    spread = float(np.percentile(t, 95) - np.percentile(t, 5))
    if spread < min_len or len(q) < 0.3 * min_len * tol:
        return None
    # The cane's line meets the peduncle's axis (ac = 0).
    along = float(mean[0] - mean[1] * e[0] / e[1])
    both = bool((q[:, 1] > 0).any() and (q[:, 1] < 0).any()
                and min((q[:, 1] > 0).sum(), (q[:, 1] < 0).sum()) >= 0.1 * len(q))
    # Where the cane's band covers the peduncle's column, and whether the column goes on
    # above it (seen from aside, the junction can lie above the crossing in the image).
    normal = np.array([-e[1], e[0]])
    half = float(np.percentile(np.abs((q - mean) @ normal), 90)) + 0.5
    band_hi = along + (half + col) * abs(e[0]) / max(abs(e[1]), 1e-6)
    # The column's evidence: wood-coloured pixels and the peduncle line's own pixels.
    lp = line.pixels[:, ::-1].astype(float) - b
    vv = np.concatenate([vv, line.pixels[:, 0]])
    uu = np.concatenate([uu, line.pixels[:, 1]])
    al = np.concatenate([al, lp @ d])
    ac = np.concatenate([ac, lp @ side])
    in_column = np.abs(ac) <= max(0.5 * line.width_px, 1.0) + 0.5
    column = in_column & (al > band_hi)
    above = None
    pixels = None
    if column.any():
        idx = np.unique((al[column] - band_hi).astype(np.int64))
        if idx[0] <= max(3.0, 0.003 / m_per_px):
            gaps = np.flatnonzero(np.diff(idx) > max(3.0, 0.004 / m_per_px))
            end = int(idx[gaps[0]] if len(gaps) else idx[-1])
            if (end - idx[0]) * m_per_px >= 0.01:
                above = band_hi + end
                sel = in_column & (al >= 0.0) & (al <= above + 1.0)
                pixels = np.column_stack([vv[sel], uu[sel]])
    return CaneCrossing(along, len(q), spread, both, band_hi, above, pixels,
                        float(abs(e[1])))


def trim_line(line: PeduncleLine, along: float, extra: NDArray[np.intp] | None = None
              ) -> PeduncleLine | None:
    """The part of ``line`` (with the ``extra`` (N, 2) v, u pixels) below ``along`` px from
    its bottom end (None if too short)."""
    pixels = line.pixels if extra is None or len(extra) == 0 else np.unique(
        np.concatenate([line.pixels, np.asarray(extra, dtype=np.intp)]), axis=0)
    px = pixels[:, ::-1].astype(float)  # u, v
    a = (px - line.bottom) @ line.direction
    keep = (a <= along) & (a >= -1.0)
    if keep.sum() < 6:
        return None
    top = line.bottom + line.direction * float(a[keep].max())
    return PeduncleLine(top, line.bottom, line.direction,
                        float(a[keep].max() - a[keep].min()) + 1.0, line.width_px,
                        pixels[keep])

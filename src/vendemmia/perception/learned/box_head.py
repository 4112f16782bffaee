"""The box head's encoding: training targets from boxes, and boxes from its maps (NumPy).

The head predicts, on the network's output grid (stride :data:`STRIDE` px of the input; a
cell ``(i, j)`` has its centre at ``(4 (j + 0.5), 4 (i + 0.5))`` input px):

- a *centre heatmap* (one logit per cell): 1 at the cell holding a box's centre, falling
  off as an elliptical Gaussian with standard deviations :data:`SIGMA_FRACTION` × the box's
  width and height (in cells, at least :data:`MIN_SIGMA`), the maximum over boxes;
- the *distances to the box's four sides* (left, top, right, bottom; four channels, the log
  of the distance in cells) from the cell's centre, supervised on the cells where the box's
  Gaussian is at least :data:`REGRESS_LEVEL` (the box whose Gaussian is largest there), each
  cell weighted by its Gaussian value, the weights of a box summing to 1.

Decoding (:func:`decode`): the cells that are local maxima of the heatmap (3 × 3) and above
a threshold are the candidate centres, their box read from the four distances, then
non-maximum suppression (:func:`nms`). Boxes are (x0, y0, x1, y1) in input px, x1 and y1
exclusive (a box one pixel wide has x1 = x0 + 1).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

STRIDE = 4
SIGMA_FRACTION = 0.54 / 6.0
MIN_SIGMA = 0.6
REGRESS_LEVEL = 0.3
PEAK_THRESHOLD = 0.05
TOP_K = 100
NMS_IOU = 0.6
LOG_SIDE_CLIP = (-4.0, 6.0)


def box_targets(boxes: NDArray[np.float64], grid: tuple[int, int],
                ignored: NDArray[np.float64] | None = None,
                valid: NDArray[np.bool_] | None = None
                ) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32],
                           NDArray[np.float32]]:
    """Targets of the box head for ``boxes`` (N, 4) in input px on a ``grid`` = (h, w) of
    cells.

    ``ignored`` (M, 4): boxes not supervised either way (e.g. mostly cut off by a crop):
    their cells are left out of the heatmap's loss. ``valid`` (h, w): cells that are on the
    image (False: padding, left out).

    Returns ``heat`` (h, w) in [0, 1], ``sides`` (4, h, w) distances in cells (left, top,
    right, bottom; 0 where not supervised), ``weight`` (h, w) (the regression weights, each
    box's summing to 1) and ``heat_mask`` (h, w) (1 supervised, 0 left out).
    """
    h, w = grid
    heat = np.zeros((h, w), np.float32)
    sides = np.zeros((4, h, w), np.float32)
    weight = np.zeros((h, w), np.float32)
    best = np.zeros((h, w), np.float32)  # the largest Gaussian seen per cell, for ownership
    owner = np.full((h, w), -1, np.int64)
    heat_mask = np.ones((h, w), np.float32) if valid is None else valid.astype(np.float32)
    xc = np.arange(w) + 0.5
    yc = np.arange(h) + 0.5
    cells = np.asarray(boxes, float).reshape(-1, 4) / STRIDE
    gaussians = []
    for k, (x0, y0, x1, y1) in enumerate(cells):
        bw, bh = x1 - x0, y1 - y0
        if bw <= 0 or bh <= 0:
            gaussians.append(None)
            continue
        ci = min(max(int(np.floor(0.5 * (y0 + y1))), 0), h - 1)
        cj = min(max(int(np.floor(0.5 * (x0 + x1))), 0), w - 1)
        sx, sy = max(SIGMA_FRACTION * bw, MIN_SIGMA), max(SIGMA_FRACTION * bh, MIN_SIGMA)
        g = np.exp(-0.5 * (((xc[None, :] - (cj + 0.5)) / sx) ** 2
                           + ((yc[:, None] - (ci + 0.5)) / sy) ** 2)).astype(np.float32)
        np.maximum(heat, g, out=heat)
        inside = ((xc[None, :] > x0) & (xc[None, :] < x1) & (yc[:, None] > y0)
                  & (yc[:, None] < y1))
        g_in = np.where(inside, g, 0.0)
        take = g_in > best
        best[take] = g_in[take]
        owner[take] = k
        gaussians.append(g_in)
    for k, g in enumerate(gaussians):
        if g is None:
            continue
        mine = (owner == k) & (g >= REGRESS_LEVEL)
        if not mine.any():
            # A box smaller than a cell: its centre cell alone (if on the box's grid).
            x0, y0, x1, y1 = cells[k]
            ci = min(max(int(np.floor(0.5 * (y0 + y1))), 0), h - 1)
            cj = min(max(int(np.floor(0.5 * (x0 + x1))), 0), w - 1)
            if owner[ci, cj] not in (-1, k):
                continue
            mine = np.zeros((h, w), bool)
            mine[ci, cj] = True
        x0, y0, x1, y1 = cells[k]
        ii, jj = np.nonzero(mine)
        px, py = jj + 0.5, ii + 0.5
        sides[:, ii, jj] = np.maximum(np.stack([px - x0, py - y0, x1 - px, y1 - py]), 0.1)
        wk = np.maximum(g[ii, jj], 1e-3)
        weight[ii, jj] = wk / wk.sum()
    if ignored is not None:
        for x0, y0, x1, y1 in np.asarray(ignored, float).reshape(-1, 4) / STRIDE:
            r0, r1 = max(int(np.floor(y0)), 0), min(int(np.ceil(y1)), h)
            c0, c1 = max(int(np.floor(x0)), 0), min(int(np.ceil(x1)), w)
            sl = (slice(r0, r1), slice(c0, c1))
            heat_mask[sl] = np.where(heat[sl] >= 0.999, heat_mask[sl], 0.0)
    if valid is not None:
        weight *= valid
    return heat, sides, weight, heat_mask


def side_distances(raw: NDArray[np.float32]) -> NDArray[np.float32]:
    """The head's raw side channels (4, h, w) (log distances) → distances in cells."""
    return np.exp(np.clip(raw, *LOG_SIDE_CLIP)).astype(np.float32)


def box_iou_matrix(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, M) IoU of boxes (x0, y0, x1, y1)."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    iw = np.clip(np.minimum(a[:, None, 2], b[None, :, 2])
                 - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    ih = np.clip(np.minimum(a[:, None, 3], b[None, :, 3])
                 - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = iw * ih
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-9)


def nms(boxes: NDArray[np.float64], scores: NDArray[np.float64], iou: float = NMS_IOU
        ) -> NDArray[np.int64]:
    """Indices of the boxes kept by greedy non-maximum suppression, by descending score."""
    order = np.argsort(-np.asarray(scores), kind="stable")
    keep: list[int] = []
    if len(order) == 0:
        return np.zeros(0, np.int64)
    overlaps = box_iou_matrix(boxes, boxes)
    suppressed = np.zeros(len(boxes), bool)
    for i in order:
        if suppressed[i]:
            continue
        keep.append(int(i))
        suppressed |= overlaps[i] > iou
    return np.asarray(keep, np.int64)


def decode(heat: NDArray[np.float32], sides: NDArray[np.float32],
           threshold: float = PEAK_THRESHOLD, top_k: int = TOP_K, nms_iou: float = NMS_IOU
           ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Boxes from the head's maps: ``heat`` (h, w) probabilities, ``sides`` (4, h, w)
    distances in cells (:func:`side_distances`).

    Returns boxes (N, 4) in input px (clipped to the grid's extent), their peak heat (N,)
    and their centre cells' flat indices (N,), by descending peak.
    """
    h, w = heat.shape
    peaks = (heat >= ndimage.maximum_filter(heat, size=3, mode="constant")) & (heat >= threshold)
    idx = np.flatnonzero(peaks)
    if idx.size == 0:
        return np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64)
    idx = idx[np.argsort(-heat.ravel()[idx], kind="stable")[:top_k]]
    ii, jj = np.unravel_index(idx, (h, w))
    px, py = jj + 0.5, ii + 0.5
    d = sides[:, ii, jj].astype(float)
    boxes = STRIDE * np.stack([px - d[0], py - d[1], px + d[2], py + d[3]], axis=1)
    boxes[:, [0, 2]] = np.clip(boxes[:, [0, 2]], 0, STRIDE * w)
    boxes[:, [1, 3]] = np.clip(boxes[:, [1, 3]], 0, STRIDE * h)
    scores = heat.ravel()[idx].astype(float)
    ok = (boxes[:, 2] - boxes[:, 0] >= 1) & (boxes[:, 3] - boxes[:, 1] >= 1)
    boxes, scores, idx = boxes[ok], scores[ok], idx[ok]
    keep = nms(boxes, scores, nms_iou)
    return boxes[keep], scores[keep], idx[keep]

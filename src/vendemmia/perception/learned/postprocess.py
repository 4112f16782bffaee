"""From the network's maps to bunch instances with calibrated scores (NumPy/OpenCV).

With the box head (:func:`box_instances`, the shipped model): the boxes decoded from the
centre heatmap and side distances (:func:`~vendemmia.perception.learned.box_head.decode`)
are the instances; each one's mask is the foreground (``p_fg > 0.5``) inside its box, a
pixel in several boxes going to the box whose centre is nearest relative to its size; a box
with no foreground pixel gets the inner ellipse of its box (:data:`FALLBACK_ELLIPSE` of
it). Its score is a logistic calibration of :data:`BOX_FEATURES` (the logit of its peak
heat, the logit of its mask's mean ``p_fg``, the share of its box its mask covers, the log
of its box's area over the image's).

With the mask head only (models without a box head), from the foreground and core maps:

1. The (2, h, w) logits are resized to the network input's size (the *work* size, four
   times theirs) and turned into probabilities: foreground ``p_fg`` and core ``p_core``.
2. Core pixels (``p_core > 0.5`` on the grown foreground) form connected components: each large
   enough one (≥ :data:`MIN_CORE_FRACTION` of the frame) seeds an instance.
3. Every foreground pixel (``p_fg > 0.5``) goes to the nearest seed of its own foreground
   component (components of the foreground grown by one pixel; a distance transform with
   labels): touching bunches, one foreground blob with
   two cores, are split along the line between their cores. A foreground component without a
   seed is an instance of its own when large enough (≥ :data:`MIN_AREA_FRACTION`).
4. Each instance's features (the logits of its mean ``p_fg`` and mean ``p_core``, its max
   ``p_core``, the log of its area over the image's) go through a logistic calibration
   (:class:`PlattCalibration`, fitted on held-out images) to give its score.
5. The labels are resized (nearest) to the frame's size: one mask per instance.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.special import expit

MIN_CORE_FRACTION = 4e-5
MIN_AREA_FRACTION = 4e-4
FEATURES = ("logit_mean_fg", "logit_mean_core", "max_core", "log_area")
BOX_FEATURES = ("logit_peak", "logit_mean_fg", "fg_fill", "log_area")
FALLBACK_ELLIPSE = 0.6
LOGIT_CLIP = 8.0
_KERNEL3 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))


@dataclass(frozen=True)
class PlattCalibration:
    """score = sigmoid(weights · features + bias); ``features`` names them
    (:data:`FEATURES` or :data:`BOX_FEATURES`)."""

    weights: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)
    bias: float = 0.0
    features: tuple[str, ...] = FEATURES

    def __call__(self, features: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 4) features → (N,) scores in [0, 1]."""
        z = np.asarray(features, dtype=float) @ np.asarray(self.weights) + self.bias
        return 1.0 / (1.0 + np.exp(-np.clip(z, -50.0, 50.0)))

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {"features": list(self.features), "weights": list(self.weights),
                "bias": self.bias}

    @classmethod
    def from_dict(cls, d: dict) -> PlattCalibration:
        """Inverse of :meth:`as_dict`."""
        return cls(tuple(float(w) for w in d["weights"]), float(d["bias"]),
                   tuple(str(f) for f in d.get("features", FEATURES)))


def fit_platt(features: NDArray[np.float64], labels: NDArray[np.bool_], l2: float = 1e-2,
              iterations: int = 100, names: tuple[str, ...] = FEATURES) -> PlattCalibration:
    """Logistic regression (Newton steps, a small L2 penalty on the weights) of ``labels``
    (N,) bool on ``features`` (N, 4), whose names are ``names``."""
    x = np.column_stack([np.asarray(features, dtype=float), np.ones(len(features))])
    y = np.asarray(labels, dtype=float)
    w = np.zeros(x.shape[1])
    reg = np.full(x.shape[1], l2)
    reg[-1] = 0.0
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-np.clip(x @ w, -50.0, 50.0)))
        grad = x.T @ (p - y) + reg * w
        hess = (x * (p * (1 - p))[:, None]).T @ x + np.diag(reg + 1e-9)
        step = np.linalg.solve(hess, grad)
        w -= step
        if np.abs(step).max() < 1e-8:
            break
    return PlattCalibration(tuple(float(v) for v in w[:-1]), float(w[-1]), tuple(names))


def probabilities(logits: NDArray[np.float32], size: tuple[int, int]
                  ) -> tuple[NDArray[np.float32], ...]:
    """(C, h, w) logits → one (H, W) probability map per channel for ``size`` = (H, W)
    (the mask head's (2, h, w): foreground and core)."""
    h, w = size
    return tuple(expit(cv2.resize(np.ascontiguousarray(ch, dtype=np.float32), (w, h),
                                  interpolation=cv2.INTER_LINEAR)).astype(np.float32)
                 for ch in logits)


def instances(p_fg: NDArray[np.float32], p_core: NDArray[np.float32]
              ) -> tuple[NDArray[np.int32], int]:
    """(H, W) instance labels (0 = none, 1..n) and n (see module docstring)."""
    h, w = p_fg.shape
    fg = (p_fg > 0.5).astype(np.uint8)
    # Connectivity on the foreground grown by a pixel: a bunch's berries with gaps are one.
    near = cv2.dilate(fg, _KERNEL3)
    n_fg, fg_cc = cv2.connectedComponents(near, connectivity=8)
    core = ((p_core > 0.5) & (near > 0)).astype(np.uint8)
    _, core_cc, stats, _ = cv2.connectedComponentsWithStats(core, connectivity=8)
    keep = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= MIN_CORE_FRACTION * h * w) + 1
    labels = np.zeros((h, w), dtype=np.int32)
    n = 0
    seeded = np.zeros(n_fg, dtype=bool)
    if keep.size:
        seeds = np.isin(core_cc, keep)
        # Nearest seed pixel's component for every pixel (seeds are the zero pixels).
        _, near = cv2.distanceTransformWithLabels((~seeds).astype(np.uint8), cv2.DIST_L2, 5,
                                                  labelType=cv2.DIST_LABEL_CCOMP)
        # Map the transform's labels to compact ids via the seed pixels.
        site_ids = near[seeds]
        uniq = np.unique(site_ids)
        lut = np.zeros(int(near.max()) + 1, dtype=np.int32)
        lut[uniq] = np.arange(1, len(uniq) + 1, dtype=np.int32)
        cand = lut[near]
        # The foreground component each seed lies in; a pixel only joins a seed of its own.
        seed_cc = np.zeros(len(uniq) + 1, dtype=np.int32)
        seed_cc[cand[seeds]] = fg_cc[seeds]
        ok = (fg > 0) & (seed_cc[cand] == fg_cc)
        labels[ok] = cand[ok]
        n = len(uniq)
        seeded[seed_cc[1:]] = True
    # Foreground components without a seed (not reached by any seed of their own).
    unlabelled = (fg > 0) & (labels == 0)
    if unlabelled.any():
        ids, counts = np.unique(fg_cc[unlabelled], return_counts=True)
        for cc_id, count in zip(ids, counts, strict=True):
            if count >= MIN_AREA_FRACTION * h * w and not seeded[cc_id]:
                n += 1
                labels[unlabelled & (fg_cc == cc_id)] = n
    if n:
        # Compact ids (an assigned seed may have lost all its pixels to none).
        present = np.unique(labels[labels > 0])
        lut = np.zeros(n + 1, dtype=np.int32)
        lut[present] = np.arange(1, len(present) + 1, dtype=np.int32)
        labels = lut[labels]
        n = len(present)
    return labels, n


def instance_features(labels: NDArray[np.int32], n: int, p_fg: NDArray[np.float32],
                      p_core: NDArray[np.float32]) -> NDArray[np.float64]:
    """(n, 4) features (:data:`FEATURES`) of instances 1..n of ``labels``."""
    if n == 0:
        return np.zeros((0, len(FEATURES)))
    flat = labels.ravel()
    area = np.bincount(flat, minlength=n + 1)[1:].astype(float)
    sum_fg = np.bincount(flat, weights=p_fg.ravel(), minlength=n + 1)[1:]
    sum_core = np.bincount(flat, weights=p_core.ravel(), minlength=n + 1)[1:]
    max_core = np.asarray(ndimage.maximum(p_core, labels, np.arange(1, n + 1)), dtype=float)
    safe = np.maximum(area, 1.0)
    return np.column_stack([_logit(sum_fg / safe), _logit(sum_core / safe),
                            max_core.reshape(-1), np.log(safe / labels.size)])


def _logit(p: NDArray[np.float64]) -> NDArray[np.float64]:
    q = np.clip(p, 1e-6, 1 - 1e-6)
    return np.clip(np.log(q / (1 - q)), -LOGIT_CLIP, LOGIT_CLIP)


def full_masks(labels: NDArray[np.int32], n: int, size: tuple[int, int]
               ) -> list[NDArray[np.bool_]]:
    """Instances 1..n of work-size ``labels`` as (H, W) bool masks for ``size`` = (H, W)."""
    up, objects = upsampled_labels(labels, n, size)
    out = []
    for k, sl in enumerate(objects):
        m = np.zeros(up.shape, dtype=bool)
        if sl is not None:
            m[sl] = up[sl] == k + 1
        out.append(m)
    return out


def upsampled_labels(labels: NDArray[np.int32], n: int, size: tuple[int, int]
                     ) -> tuple[NDArray[np.uint16], list[tuple[slice, slice] | None]]:
    """Work-size ``labels`` resized (nearest) to ``size`` = (H, W), and the bounding slices
    of instances 1..n in it (None for an instance with no pixel left); with none (n = 0),
    an empty array and no slices."""
    h, w = size
    if n == 0:
        return np.zeros((0, 0), np.uint16), []
    up = cv2.resize(labels.astype(np.uint16), (w, h), interpolation=cv2.INTER_NEAREST)
    return up, ndimage.find_objects(up, max_label=n)


def box_instances(boxes: NDArray[np.float64], peaks: NDArray[np.float64],
                  p_fg: NDArray[np.float32]
                  ) -> tuple[NDArray[np.int32], NDArray[np.float64]]:
    """Disjoint masks of decoded boxes (see module docstring) and their features.

    ``boxes`` (n, 4) in work-size px (x0, y0, x1, y1, x1 and y1 exclusive), ``peaks`` (n,)
    their peak heat, ``p_fg`` (H, W) the foreground probability at the work size. Returns
    (H, W) labels (0 none, k + 1 for box k) and (n, 4) features (:data:`BOX_FEATURES`).
    """
    h, w = p_fg.shape
    n = len(boxes)
    labels = np.zeros((h, w), np.int32)
    if n == 0:
        return labels, np.zeros((0, len(BOX_FEATURES)))
    fg = p_fg > 0.5
    best = np.full((h, w), np.inf, np.float32)
    spans = []
    for k, (x0, y0, x1, y1) in enumerate(boxes):
        c0, r0 = max(int(np.floor(x0)), 0), max(int(np.floor(y0)), 0)
        c1, r1 = min(int(np.ceil(x1)), w), min(int(np.ceil(y1)), h)
        spans.append((r0, r1, c0, c1))
        if r1 <= r0 or c1 <= c0:
            continue
        yy = (np.arange(r0, r1, dtype=np.float32)[:, None] + 0.5 - 0.5 * (y0 + y1)) \
            / max(0.5 * (y1 - y0), 0.5)
        xx = (np.arange(c0, c1, dtype=np.float32)[None, :] + 0.5 - 0.5 * (x0 + x1)) \
            / max(0.5 * (x1 - x0), 0.5)
        dist = xx**2 + yy**2
        sub_best = best[r0:r1, c0:c1]
        take = fg[r0:r1, c0:c1] & (dist < sub_best)
        sub_best[take] = dist[take]
        labels[r0:r1, c0:c1][take] = k + 1
    flat = labels.ravel()
    area = np.bincount(flat, minlength=n + 1)[1:].astype(float)
    sum_fg = np.bincount(flat, weights=p_fg.ravel(), minlength=n + 1)[1:]
    mean_fg = sum_fg / np.maximum(area, 1.0)
    box_area = np.array([max((r1 - r0) * (c1 - c0), 1) for r0, r1, c0, c1 in spans], float)
    fill = area / box_area
    for k in np.flatnonzero(area == 0):
        r0, r1, c0, c1 = spans[k]
        if r1 <= r0 or c1 <= c0:
            continue
        # No foreground in the box (e.g. a bunch behind leaves): its inner ellipse.
        ell = np.zeros((r1 - r0, c1 - c0), np.uint8)
        axes = (max(round(0.5 * FALLBACK_ELLIPSE * (c1 - c0)), 1),
                max(round(0.5 * FALLBACK_ELLIPSE * (r1 - r0)), 1))
        cv2.ellipse(ell, ((c1 - c0) // 2, (r1 - r0) // 2), axes, 0.0, 0.0, 360.0, 1, -1)
        sub = labels[r0:r1, c0:c1]
        put = (ell > 0) & (sub == 0)
        sub[put] = k + 1
        mean_fg[k] = float(p_fg[r0:r1, c0:c1][put].mean()) if put.any() else 0.0
    feats = np.column_stack([_logit(np.asarray(peaks, float)), _logit(mean_fg), fill,
                             np.log(box_area / (h * w))])
    return labels, feats

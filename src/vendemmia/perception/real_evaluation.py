"""Evaluation of a bunch detector on real photos (``vendemmia eval perception --real PATH``).

The folder is COCO: ``annotations.json`` (category ``bunch``, boxes, optional polygon masks)
beside the images. Each photo becomes an :class:`~vendemmia.camera.RgbdFrame` with a constant
depth of :data:`PHOTO_DEPTH` m and a pinhole of focal length :data:`FOCAL_FRACTION` × width
(photos have no depth: the classical backend needs some, the learned one ignores it).

Scoring (bunches only; real photos have no peduncle labels):

- a detection matches a true bunch at box IoU ≥ 0.5 (the detection's box is its mask's),
  one to one, greedily by descending score;
- precision, recall and F1 count the detections with score ≥ ``min_score`` (0.5 by default:
  with calibrated scores, a detection is then more likely right than wrong); the same at the
  pipeline's 0.9 is reported beside;
- F1 at each score threshold 0.05, 0.10, …, 0.95 too, and the threshold of the best: on
  held-out photos (``--split calibration``), the operating point to use on others
  (``--min-score``); with calibrated probabilities the F1-best threshold lies near half the
  best F1, below 0.5;
- AP50: the area under the interpolated precision-recall curve (101 recall points) over all
  detections sorted by score, at IoU 0.5;
- the false-confident rate: detections with score ≥ 0.9 that match no true bunch, over the
  detections with score ≥ 0.9;
- on the images whose bunches all carry masks, the same F1 at *mask* IoU ≥ 0.5;
- time: the mean ``detect`` time per photo (ms), and per 640×480 frame (the photos resized).
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from vendemmia.camera import CameraIntrinsics, RgbdFrame
from vendemmia.errors import InputError
from vendemmia.perception.learned.data import instance_masks, load_coco, read_rgb
from vendemmia.perception.types import BUNCH

PHOTO_DEPTH = 1.0
FOCAL_FRACTION = 0.9
CONFIDENT = 0.9
TIMED_FRAMES = 10
#: The score thresholds at which F1 is also given (``f1_by_min_score``, ``best_min_score``).
SCORE_THRESHOLDS = tuple(round(0.05 * k, 2) for k in range(1, 20))


def photo_frame(rgb: NDArray[np.uint8], name: str = "photo") -> RgbdFrame:
    """An RGB photo as a frame with constant depth (see module docstring)."""
    h, w = rgb.shape[:2]
    k = CameraIntrinsics(w, h, FOCAL_FRACTION * w, FOCAL_FRACTION * w, (w - 1) / 2.0,
                         (h - 1) / 2.0)
    return RgbdFrame(np.ascontiguousarray(rgb), np.full((h, w), PHOTO_DEPTH, np.float32), k,
                     name=name)


def box_iou(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, M) IoU of boxes (x0, y0, x1, y1) ``a`` (N, 4) and ``b`` (M, 4)."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 2], b[None, :, 2])
    y1 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-9)


def mask_iou(dets: list[NDArray[np.bool_]], truths: list[NDArray[np.bool_]]
             ) -> NDArray[np.float64]:
    """(N, M) IoU of boolean masks."""
    out = np.zeros((len(dets), len(truths)))
    for i, d in enumerate(dets):
        for j, t in enumerate(truths):
            inter = int(np.count_nonzero(d & t))
            if inter:
                out[i, j] = inter / int(np.count_nonzero(d | t))
    return out


def greedy_match(iou: NDArray[np.float64], scores: NDArray[np.float64],
                 threshold: float = 0.5) -> NDArray[np.bool_]:
    """Per detection, whether it matches a truth (one to one, by descending score)."""
    matched = np.zeros(iou.shape[0], dtype=bool)
    taken = np.zeros(iou.shape[1], dtype=bool)
    for i in np.argsort(-scores, kind="stable"):
        if iou.shape[1] == 0:
            break
        cand = np.where(taken, -1.0, iou[i])
        j = int(np.argmax(cand))
        if cand[j] >= threshold:
            matched[i] = True
            taken[j] = True
    return matched


def average_precision(scores: NDArray[np.float64], hits: NDArray[np.bool_], n_true: int
                      ) -> float | None:
    """101-point interpolated AP of detections (``scores``, ``hits``) over ``n_true``."""
    if n_true == 0:
        return None
    order = np.argsort(-scores, kind="stable")
    tp = np.cumsum(hits[order])
    fp = np.cumsum(~hits[order])
    recall = tp / n_true
    precision = tp / np.maximum(tp + fp, 1)
    # Precision envelope (non-increasing from the right).
    env = np.maximum.accumulate(precision[::-1])[::-1] if len(precision) else precision
    ap = 0.0
    for r in np.linspace(0.0, 1.0, 101):
        idx = np.searchsorted(recall, r, side="left")
        ap += float(env[idx]) if idx < len(env) else 0.0
    return ap / 101.0


def _prf(tp: int, n_det: int, n_true: int) -> tuple[float | None, float | None, float | None]:
    p = tp / n_det if n_det else None
    r = tp / n_true if n_true else None
    f = 2 * p * r / (p + r) if p is not None and r is not None and p + r > 0 else (
        0.0 if p is not None and r is not None else None)
    return p, r, f


def _right_at(matches: list[tuple[NDArray[np.float64], NDArray[np.float64]]], min_score: float
              ) -> tuple[int, int]:
    """Over photos of (scores, detection × truth box IoU): the detections with score ≥
    ``min_score`` that match a true bunch, and all of them."""
    right = count = 0
    for scores, iou in matches:
        keep = scores >= min_score
        right += int(greedy_match(iou[keep], scores[keep]).sum())
        count += int(keep.sum())
    return right, count


def evaluate_real(folder: str | Path, detector, backend: str = "", min_score: float = 0.5,
                  images: list | None = None) -> dict:
    """Figures of ``detector`` on the COCO folder (see module docstring); ``images``: a
    subset of :func:`~vendemmia.perception.learned.data.load_coco`'s list instead of all."""
    if not 0.0 <= float(min_score) <= 1.0:
        raise InputError("min_score", f"must be in [0, 1], got {min_score!r}")
    photos = images if images is not None else load_coco(folder)
    if not photos:
        raise InputError("real", f"no images in {folder}")
    all_scores, all_hits = [], []
    n_true = 0
    matches: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []  # per photo
    mask_counts = {"tp": 0, "det": 0, "true": 0, "images": 0}
    ms = []
    for im in photos:
        rgb = read_rgb(im.path)
        frame = photo_frame(rgb, im.name)
        t0 = time.perf_counter()
        dets = [d for d in detector.detect(frame) if d.kind == BUNCH]
        ms.append(1000.0 * (time.perf_counter() - t0))
        scores = np.array([d.score for d in dets], dtype=float)
        boxes = np.array([[d.bbox[0], d.bbox[1], d.bbox[2] + 1, d.bbox[3] + 1] for d in dets],
                         dtype=float).reshape(-1, 4)
        iou = box_iou(boxes, im.boxes)
        n_true += len(im.boxes)
        all_scores.append(scores)
        all_hits.append(greedy_match(iou, scores))
        matches.append((scores, iou))
        if im.has_masks and len(im.boxes) and all(len(p) for p in im.polygons):
            truths = instance_masks(im, rgb.shape[:2])
            keep = scores >= min_score
            miou = mask_iou([d.mask for d, k in zip(dets, keep, strict=True) if k],
                            [t for t in truths if t is not None])
            mask_counts["tp"] += int(greedy_match(miou, scores[keep]).sum())
            mask_counts["det"] += int(keep.sum())
            mask_counts["true"] += len(truths)
            mask_counts["images"] += 1
    timed = []
    for im in photos[:TIMED_FRAMES]:
        rgb = cv2.resize(read_rgb(im.path), (640, 480), interpolation=cv2.INTER_AREA)
        frame = photo_frame(rgb, im.name)
        t0 = time.perf_counter()
        detector.detect(frame)
        timed.append(1000.0 * (time.perf_counter() - t0))
    scores = np.concatenate(all_scores) if all_scores else np.zeros(0)
    hits = np.concatenate(all_hits) if all_hits else np.zeros(0, bool)
    tp, n_det = _right_at(matches, float(min_score))
    tp9, n_det9 = _right_at(matches, CONFIDENT)
    p, r, f = _prf(tp, n_det, n_true)
    p9, r9, f9 = _prf(tp9, n_det9, n_true)
    f1_by_score = {thr: _prf(*_right_at(matches, thr), n_true)[2] or 0.0
                   for thr in SCORE_THRESHOLDS}
    best = max(f1_by_score, key=lambda thr: (f1_by_score[thr], -thr))
    mp, mr, mf = _prf(mask_counts["tp"], mask_counts["det"], mask_counts["true"])
    return {
        "backend": backend,
        "folder": str(folder),
        "images": len(photos),
        "true_bunches": n_true,
        "min_score": float(min_score),
        "bunch_precision": p, "bunch_recall": r, "bunch_f1": f,
        "bunch_tp": tp, "detections": n_det,
        "bunch_precision_at_0.9": p9, "bunch_recall_at_0.9": r9, "bunch_f1_at_0.9": f9,
        "ap50": average_precision(scores, hits, n_true),
        "f1_by_min_score": {f"{thr:.2f}": value for thr, value in f1_by_score.items()},
        "best_min_score": best, "best_f1": f1_by_score[best],
        "confident_detections": n_det9,
        "false_confident": n_det9 - tp9,
        "false_confident_rate": (n_det9 - tp9) / n_det9 if n_det9 else 0.0,
        "mask_images": mask_counts["images"],
        "mask_precision": mp, "mask_recall": mr, "mask_f1": mf,
        "ms_per_image": float(np.mean(ms)),
        "ms_per_640x480_frame": float(np.median(timed)) if timed else None,
    }


def format_real(f: dict) -> str:
    """A readable summary of :func:`evaluate_real`'s figures."""
    def fmt(x: object) -> str:
        return "n/a" if x is None else f"{float(x):.3f}"

    return "\n".join([
        f"{f['backend'] or 'detector'} on {f['images']} real photos ({f['true_bunches']} "
        f"bunches) in {f['folder']}",
        f"  bunches (box IoU 0.5, score >= {f['min_score']:g}): precision "
        f"{fmt(f['bunch_precision'])}  recall {fmt(f['bunch_recall'])}  F1 "
        f"{fmt(f['bunch_f1'])}  ({f['bunch_tp']} of {f['detections']} detections right)",
        f"  at score >= 0.9: precision {fmt(f['bunch_precision_at_0.9'])}  recall "
        f"{fmt(f['bunch_recall_at_0.9'])}  F1 {fmt(f['bunch_f1_at_0.9'])}",
        f"  AP50 {fmt(f['ap50'])};  the best F1 on these photos, {fmt(f['best_f1'])}, at "
        f"score >= {f['best_min_score']:g}",
        f"  false-confident rate (score >= 0.9, no match): {fmt(f['false_confident_rate'])} "
        f"({f['false_confident']} of {f['confident_detections']})",
        f"  masks (mask IoU 0.5, {f['mask_images']} images): precision "
        f"{fmt(f['mask_precision'])}  recall {fmt(f['mask_recall'])}  F1 {fmt(f['mask_f1'])}",
        f"  time: {f['ms_per_image']:.1f} ms per photo, "
        f"{fmt(f['ms_per_640x480_frame'])} ms per 640x480 frame",
    ])

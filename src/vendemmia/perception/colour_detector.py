"""The classical detector: colour/texture pixel classes, depth clustering, peduncle lines.

One module (≈ 560 lines) on purpose: the detector's stages below are the methods of one
class that share its configuration and the frame's intermediate masks and clusters; apart,
every stage would take them all as arguments.

1. *Pixel classes* (:mod:`~vendemmia.perception.pixel_model`) at half resolution, only on
   pixels with a depth reading within ``[min_range, max_range]`` (the sky, the far ground
   and anything out of the camera's range are skipped).
2. *Bunch instances*: the bunch pixels are back-projected to the world and clustered on the
   horizontal plane (a 1 cm occupancy grid, smoothed, connected components), and split again
   by the image's connected components: bunches a hand apart along the row may touch on the
   grid but are apart in the image, while two bunches that overlap in the image (one behind
   the other) fall into different horizontal clusters. Pieces at the same horizontal place
   (a bunch cut in two by a leaf) are merged back. Every instance becomes a mask (closed,
   upsampled to full resolution); the masks are disjoint. Seen close up (a wrist's second
   look), a bunch's mask loses the thin structures rising from its top (its peduncle, whose
   pixels can pass for a green bunch's).
3. *Peduncles*: for each bunch, a region above its top (projected from a world box) is
   searched; peduncle-coloured pixels (close up, any pixel of the bunch or peduncle classes
   outside the bunches' masks) vote for their offset across world "up"; each peak's band is
   fitted with a line (:func:`~vendemmia.perception.localisation.peduncle_line`). Its top
   end is where it hangs from the cane. Close up, it is where the peduncle's surface ends in
   depth (:func:`~vendemmia.perception.junction.depth_junction`): seen from aside, the cane
   passing behind the peduncle crosses its image line away from the junction. Farther away,
   the cane is found as a straight line of wood-coloured pixels crossing the peduncle's line
   (:func:`~vendemmia.perception.image_lines.cane_crossing`), and the line is trimmed at the
   crossing (the peduncle's pixels go on above it, along the cane). The candidate's shape
   (length, width, tilt, gap to the bunch's top, the cane crossing, depth consistency with
   the bunch, agreement of the two cut-point estimates) is the feature vector of its score.
4. *Scores* come from :mod:`~vendemmia.perception.score` (calibrated logistic models).

Nothing but the frame is read: no segmentation, no ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from vendemmia.camera import RgbdFrame
from vendemmia.errors import InputError
from vendemmia.perception import localisation as loc
from vendemmia.perception.detector import check_frame
from vendemmia.perception.junction import depth_junction
from vendemmia.perception.pixel_model import (
    CLASS_BUNCH,
    CLASS_PEDUNCLE,
    PixelModel,
    default_pixel_model,
    pixel_features,
)
from vendemmia.perception.score import (
    LogisticCalibration,
    bunch_calibration,
    peduncle_calibration,
    peduncle_gate,
)
from vendemmia.perception.types import BUNCH, PEDUNCLE, Detection, mask_bbox
from vendemmia.validation import FloatArray, as_positive

_KERNEL3 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
MERGE_DISTANCE = 0.045  # m: two pieces closer than this on the horizontal plane are one bunch
MERGE_SAME = 0.07  # m: the same, for two pieces of one horizontal cluster (split in the image)
DOUBTFUL_PROB = 0.85  # mean bunch probability below which a small piece is not merged
STEM_WIDTH = 0.0085  # m, a peduncle's (or thin cane's) width
STEM_OPENING = 1.6   # opening disc of a close bunch's mask, in stem widths
MIN_STEM_KERNEL = 7  # px at half resolution: smaller openings are not applied
STEM_HEIGHT = 0.025  # m: a piece the opening removes that is taller is a stem
STEM_PIECE = 0.1     # of the largest piece: smaller ones left over without the stems go
CLOSE_RANGE = 0.5    # m: a bunch nearer than this is seen close up (a wrist's second look)


@dataclass(frozen=True)
class ColourDetectorConfig:
    """Parameters of :class:`ColourDetector`.

    Attributes:
        min_range, max_range: m, depth readings outside are ignored.
        bunch_threshold: pixel probability above which a pixel is a bunch pixel.
        peduncle_threshold: same for peduncle pixels.
        cell: m, the horizontal clustering grid.
        min_bunch_pixels: full-resolution pixels below which a cluster is dropped.
        peduncle_search_height: m above the bunch's top searched for its peduncle.
        peduncle_search_margin: m, the search box's horizontal half-size beyond the bunch's.
    """

    min_range: float = 0.2
    max_range: float = 2.0
    bunch_threshold: float = 0.5
    peduncle_threshold: float = 0.5
    cell: float = 0.01
    min_bunch_pixels: int = 300
    peduncle_search_height: float = 0.13
    peduncle_search_margin: float = 0.04

    def __post_init__(self) -> None:
        for name in ("min_range", "max_range", "cell", "peduncle_search_height",
                     "peduncle_search_margin"):
            as_positive(name, getattr(self, name))
        if self.max_range <= self.min_range:
            raise InputError("max_range", "must be larger than min_range")
        for name in ("bunch_threshold", "peduncle_threshold"):
            value = float(getattr(self, name))
            if not 0.0 < value < 1.0:
                raise InputError(name, f"must be in (0, 1), got {value!r}")
        if int(self.min_bunch_pixels) < 1:
            raise InputError("min_bunch_pixels", "must be >= 1")


@dataclass(frozen=True)
class PeduncleCandidate:
    """A peduncle candidate with its line and features (internal, exposed for tests)."""

    mask: NDArray[np.bool_]
    line: loc.PeduncleLine
    features: tuple[float, ...]


def _cluster_horizontal(points: FloatArray, cell: float) -> NDArray[np.int32]:
    """Cluster labels (0-based, −1 = noise) of world points on the horizontal plane."""
    xy = points[:, :2]
    med = np.median(xy, axis=0)
    near = np.all(np.abs(xy - med) < 2.5, axis=1)
    labels = np.full(len(points), -1, dtype=np.int32)
    if near.sum() == 0:
        return labels
    xy = xy[near]
    lo = xy.min(axis=0) - 3 * cell
    idx = np.floor((xy - lo) / cell).astype(np.int64)
    shape = idx.max(axis=0) + 4
    flat = idx[:, 0] * shape[1] + idx[:, 1]
    grid = np.bincount(flat, minlength=int(shape[0] * shape[1])).astype(np.float32)
    grid = cv2.GaussianBlur(grid.reshape(int(shape[0]), int(shape[1])), (5, 5), 0.8)
    occupied = (grid > 0.6).astype(np.uint8)
    _, lab = cv2.connectedComponents(occupied, connectivity=8)
    out = lab[idx[:, 0], idx[:, 1]].astype(np.int32) - 1
    labels[near] = out
    return labels


def _split_instances(mask: NDArray[np.uint8], v: NDArray[np.intp], u: NDArray[np.intp],
                     pw: FloatArray, horizontal: NDArray[np.int32],
                     prob: NDArray[np.float32]) -> NDArray[np.int32]:
    """Instance labels of the bunch pixels: image components ∩ horizontal clusters, merged
    back when two pieces lie at the same horizontal place (one bunch cut by a leaf).

    Neighbouring bunches touching in the horizontal grid (bunches a hand apart along the row)
    are separate in the image; bunches overlapping in the image (one behind the other) are
    separate on the horizontal plane; a bunch split by a leaf (or, seen close, by its own
    peduncle or the gripper's fingers) has pieces at nearly one position. A small, doubtful
    piece (low mean bunch probability ``prob``: e.g. the olive rim of a leaf in front) is not
    merged into a bigger one.
    """
    _, cc = cv2.connectedComponents(mask, connectivity=8)
    comp = cc[v, u].astype(np.int64)
    ok = horizontal >= 0
    key = np.where(ok, comp * (int(horizontal.max(initial=0)) + 2) + horizontal, -1)
    labels = np.full(len(v), -1, dtype=np.int32)
    if not ok.any():
        return labels
    keys, inv = np.unique(key[ok], return_inverse=True)
    n = len(keys)
    hlab = keys % (int(horizontal.max(initial=0)) + 2)
    counts = np.bincount(inv, minlength=n)
    xy = pw[ok, :2]
    z = pw[ok, 2]
    med = np.zeros((n, 2))
    zr = np.zeros((n, 2))
    order = np.argsort(inv, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)])
    pr = prob[ok]
    uo = u[ok]
    mean_p = np.zeros(n)
    ur = np.zeros((n, 2))
    for k in range(n):
        idx = order[starts[k]: starts[k + 1]]
        med[k] = np.median(xy[idx], axis=0)
        zr[k] = (z[idx].min(), z[idx].max())
        mean_p[k] = float(pr[idx].mean())
        ur[k] = (uo[idx].min(), uo[idx].max())
    parent = np.arange(n)

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    big = np.flatnonzero(counts >= 3)
    for i in big:
        for j in big:
            if j <= i:
                continue
            same = hlab[i] == hlab[j]
            close = float(np.linalg.norm(med[i] - med[j])) < (MERGE_SAME if same
                                                               else MERGE_DISTANCE)
            vertical = min(zr[i, 1], zr[j, 1]) - max(zr[i, 0], zr[j, 0]) > -0.12
            small, big_ = (i, j) if counts[i] < counts[j] else (j, i)
            doubtful = (mean_p[small] < DOUBTFUL_PROB
                        and counts[small] < 0.3 * counts[big_])
            # One piece above the other: they must share image columns (a leaf across a
            # bunch), not sit side by side (a leaf's rim above and beside a bunch).
            stacked = zr[i, 1] < zr[j, 0] or zr[j, 1] < zr[i, 0]
            shared = min(ur[i, 1], ur[j, 1]) - max(ur[i, 0], ur[j, 0])
            narrow = min(ur[i, 1] - ur[i, 0], ur[j, 1] - ur[j, 0]) + 1.0
            if stacked and shared < 0.5 * narrow:
                continue
            if close and vertical and not doubtful:
                parent[find(int(i))] = find(int(j))
    roots = np.array([find(k) for k in range(n)])
    _, merged = np.unique(roots, return_inverse=True)
    labels[ok] = merged[inv].astype(np.int32)
    return labels


def _without_stems(mask: NDArray[np.uint8], depth: NDArray[np.float32], f_px: float
                   ) -> NDArray[np.bool_]:
    """A close bunch's mask without the thin structures rising from it (its peduncle, a cane:
    seen close, their pixels can pass for a green bunch's).

    An opening by a disc ``STEM_OPENING`` × the peduncle's width at the bunch's depth
    removes thin parts and nibbles the outline's berries; of what it removes, the connected
    pieces taller than ``STEM_HEIGHT`` are stems and leave the mask, with the pieces smaller
    than ``STEM_PIECE`` of the largest that lie wholly above it; the rest stays. Only
    where the disc is at least ``MIN_STEM_KERNEL`` px (far away the berries themselves are
    that small). ``mask`` and ``depth`` at one resolution, ``f_px`` its focal length (px).
    """
    keep = mask.astype(bool)
    z = depth[keep & (depth > 0)]
    if len(z) < 10:
        return keep
    z_bunch = float(np.median(z))
    size = round(STEM_OPENING * STEM_WIDTH * f_px / z_bunch)
    if size < MIN_STEM_KERNEL:
        return keep
    size += 1 - size % 2
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    body = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel).astype(bool)
    n, labels, stats, _ = cv2.connectedComponentsWithStats((keep & ~body).astype(np.uint8), 8)
    tall = np.flatnonzero(stats[1:, cv2.CC_STAT_HEIGHT] >= STEM_HEIGHT * f_px / z_bunch) + 1
    if n > 1 and tall.size:
        keep &= ~np.isin(labels, tall)
        # Small pieces wholly above the bunch (bits of a leaf or of a cane up there) go too.
        n, labels, stats, _ = cv2.connectedComponentsWithStats(keep.astype(np.uint8), 8)
        if n > 2:
            areas = stats[1:, cv2.CC_STAT_AREA]
            top = stats[1 + int(np.argmax(areas)), cv2.CC_STAT_TOP]
            bottom = stats[1:, cv2.CC_STAT_TOP] + stats[1:, cv2.CC_STAT_HEIGHT]
            gone = np.flatnonzero((areas < STEM_PIECE * areas.max()) & (bottom <= top)) + 1
            keep &= ~np.isin(labels, gone)
    return keep


class ColourDetector:
    """The classical OpenCV/NumPy detector (see module docstring)."""

    def __init__(self, config: ColourDetectorConfig | None = None,
                 pixel_model: PixelModel | None = None,
                 bunch_score: LogisticCalibration | None = None,
                 peduncle_score: LogisticCalibration | None = None) -> None:
        self.config = config or ColourDetectorConfig()
        self.pixel_model = pixel_model or default_pixel_model()
        self.bunch_score = bunch_score or bunch_calibration()
        self.peduncle_score = peduncle_score or peduncle_calibration()

    # ------------------------------------------------------------------ bunches

    def bunch_probability(self, frame: RgbdFrame) -> tuple[NDArray[np.float32],
                                                           NDArray[np.float32]]:
        """Half-resolution (H/2, W/2, 3) class probabilities and the matching depth."""
        h, w = frame.depth.shape
        small = cv2.resize(frame.rgb, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        depth = frame.depth[: 2 * (h // 2): 2, : 2 * (w // 2): 2]
        cfg = self.config
        valid = (depth >= cfg.min_range) & (depth <= cfg.max_range)
        # Leaf-green pixels (green well above red) are never bunch or peduncle: not classified.
        r = small[..., 0].astype(np.int32)
        valid &= small[..., 1].astype(np.int32) * 10 <= 16 * r + 77
        prob = np.zeros((*small.shape[:2], 3), dtype=np.float32)
        prob[..., 0] = 1.0
        if valid.any():
            feats = pixel_features(small, 5)
            prob[valid] = self.pixel_model.probabilities(feats[valid])
        return prob, depth

    def _bunch_masks(self, frame: RgbdFrame, prob: NDArray[np.float32],
                     depth: NDArray[np.float32]) -> list[NDArray[np.bool_]]:
        cfg = self.config
        pb = prob[..., CLASS_BUNCH]
        mask = (pb > cfg.bunch_threshold).astype(np.uint8)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _KERNEL3)
        v, u = np.nonzero(mask)
        if len(v) < 10:
            return []
        pw = frame.pixel_to_world(2.0 * u + 0.5, 2.0 * v + 0.5, depth[v, u].astype(np.float64))
        labels = _split_instances(mask, v, u, pw, _cluster_horizontal(pw, cfg.cell),
                                  pb[v, u])
        h2, w2 = mask.shape
        h, w = frame.depth.shape
        masks = []
        taken = np.zeros((h2, w2), dtype=bool)
        ok = labels >= 0
        if not ok.any():
            return masks
        counts = np.bincount(labels[ok])
        order = np.argsort(labels[ok], kind="stable")
        vs, us = v[ok][order], u[ok][order]
        starts = np.concatenate([[0], np.cumsum(counts)])
        for lab in np.argsort(-counts):
            if counts[lab] * 4 < cfg.min_bunch_pixels:
                break
            pv, pu = vs[starts[lab]: starts[lab + 1]], us[starts[lab]: starts[lab + 1]]
            # Work on the instance's bounding box (with a margin for the closing).
            r0, r1 = max(int(pv.min()) - 2, 0), min(int(pv.max()) + 3, h2)
            c0, c1 = max(int(pu.min()) - 2, 0), min(int(pu.max()) + 3, w2)
            m = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
            m[pv - r0, pu - c0] = 1
            m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, _KERNEL3)
            m = _without_stems(m, depth[r0:r1, c0:c1], frame.intrinsics.fx / 2.0)
            m &= ~taken[r0:r1, c0:c1]
            # Drop specks far from the instance's main body.
            n, cc, stats, _ = cv2.connectedComponentsWithStats(m.astype(np.uint8), 8)
            if n > 2:
                areas = stats[1:, cv2.CC_STAT_AREA]
                keep = np.flatnonzero(areas >= max(4, 0.05 * areas.max())) + 1
                m = np.isin(cc, keep)
            if m.sum() * 4 < cfg.min_bunch_pixels:
                continue
            taken[r0:r1, c0:c1] |= m
            full = np.zeros((h, w), dtype=bool)
            up = np.repeat(np.repeat(m, 2, axis=0), 2, axis=1)
            fr0, fc0 = 2 * r0, 2 * c0
            fr1, fc1 = min(fr0 + up.shape[0], h), min(fc0 + up.shape[1], w)
            full[fr0:fr1, fc0:fc1] = up[: fr1 - fr0, : fc1 - fc0]
            masks.append(full)
        return masks

    def _bunch_features(self, frame: RgbdFrame, mask: NDArray[np.bool_],
                        prob: NDArray[np.float32], geo: loc.BunchGeometry | None,
                        bbox: tuple[int, int, int, int]) -> tuple[float, ...]:
        u0, v0, u1, v1 = bbox
        crop = mask[v0: v1 + 1, u0: u1 + 1]
        small = crop[(v0 % 2)::2, (u0 % 2)::2]
        pcrop = prob[(v0 + 1) // 2: (v0 + 1) // 2 + small.shape[0],
                     (u0 + 1) // 2: (u0 + 1) // 2 + small.shape[1], CLASS_BUNCH]
        small = small[: pcrop.shape[0], : pcrop.shape[1]]
        mean_prob = float(pcrop[small].mean()) if small.any() else 0.0
        area = int(crop.sum())
        dcrop = frame.depth[v0: v1 + 1, u0: u1 + 1][crop]
        valid = float((dcrop > 0).mean()) if area else 0.0
        fill = area / max(1, (u1 - u0 + 1) * (v1 - v0 + 1))
        if geo is not None:
            width = 2.0 * geo.half_width
            height = float(geo.estimate.extent[2])
        else:
            width = height = 0.0
        z = dcrop[dcrop > 0]
        spread = float(np.std(z)) if len(z) > 2 else 0.5
        gray = cv2.cvtColor(frame.rgb[v0: v1 + 1, u0: u1 + 1], cv2.COLOR_RGB2GRAY)
        lap = cv2.Laplacian(gray, cv2.CV_32F, ksize=3)
        texture = float(np.abs(lap)[crop].mean()) / 10.0
        h, w = mask.shape
        border = ((u0 <= 1) + (v0 <= 1) + (u1 >= w - 2) + (v1 >= h - 2)) / 4.0
        log_range = float(np.log(max(float(np.median(z)), 0.05))) if len(z) else 0.0
        return (mean_prob, float(np.log(max(area, 1))), valid, min(width, 0.5),
                min(height, 0.6), fill, texture, min(spread, 0.5), float(border), log_range)

    # ------------------------------------------------------------------ peduncles

    def _search_box(self, frame: RgbdFrame, geo: loc.BunchGeometry
                    ) -> tuple[int, int, int, int] | None:
        cfg = self.config
        top = geo.estimate.top
        r = geo.half_width + cfg.peduncle_search_margin
        corners = np.array([[top[0] + dx, top[1] + dy, top[2] + dz]
                            for dx in (-r, r) for dy in (-r, r)
                            for dz in (-0.02, cfg.peduncle_search_height)])
        rc = (corners - frame.camera_to_world[:3, 3]) @ frame.camera_to_world[:3, :3]
        if (rc[:, 2] <= 0.05).any():
            return None
        return loc.pixel_box(frame.world_to_pixel(corners), frame.depth.shape, 4)

    def peduncle_candidates(self, frame: RgbdFrame, geo: loc.BunchGeometry,
                            prob: NDArray[np.float32], depth: NDArray[np.float32],
                            bunch_union: NDArray[np.bool_]) -> list[PeduncleCandidate]:
        """Peduncle candidates above the bunch ``geo``.

        ``prob`` and ``depth`` are the half-resolution class probabilities and depth,
        ``bunch_union`` the half-resolution union of the bunch masks. Peduncle-coloured
        pixels in the search box, at a depth consistent with the bunch (or without depth),
        vote for their lateral offset from the bunch's top along world "up"; each peak
        (at most two) gives a band of pixels, fitted by a line walked up from the bottom.
        """
        box = self._search_box(frame, geo)
        if box is None or not np.isfinite(geo.top_pixel).all():
            return []
        u0, v0, u1, v1 = (c // 2 for c in box)
        h2, w2 = prob.shape[:2]
        u1, v1 = min(u1, w2 - 1), min(v1, h2 - 1)
        pp = prob[v0: v1 + 1, u0: u1 + 1]
        ped = pp[..., CLASS_PEDUNCLE]
        z_axis = max(geo.axis_depth_top, 0.05)
        d = depth[v0: v1 + 1, u0: u1 + 1]
        depth_ok = (d == 0) | ((d > z_axis - 0.08) & (d < z_axis + 0.06))
        if z_axis <= CLOSE_RANGE:
            # Close up, a green peduncle's pixels can pass for a white bunch's: outside the
            # bunch masks (whose stems the opening removed), either class counts.
            ped = ped + pp[..., CLASS_BUNCH]
            cand = ped > self.config.peduncle_threshold
        else:
            cand = (ped > self.config.peduncle_threshold) & (ped >= pp[..., CLASS_BUNCH])
        cand &= depth_ok & ~bunch_union[v0: v1 + 1, u0: u1 + 1]
        vv, uu = np.nonzero(cand)
        if len(vv) < 4:
            return []
        weight = ped[vv, uu]
        uf, vf = 2.0 * (uu + u0) + 0.5, 2.0 * (vv + v0) + 0.5
        up = loc.image_up(frame, geo.estimate.top)
        side = np.array([-up[1], up[0]])
        rel = np.column_stack([uf, vf]) - geo.top_pixel
        along, across = rel @ up, rel @ side
        m_per_px = z_axis / frame.intrinsics.fx
        w_exp = max(0.007 / m_per_px, 2.0)
        reach = (geo.half_width + self.config.peduncle_search_margin) / m_per_px
        sel = (along > -0.02 / m_per_px) & (along < self.config.peduncle_search_height
                                             / m_per_px) & (np.abs(across) < reach)
        if sel.sum() < 4:
            return []
        bins = np.floor(across[sel] + reach).astype(np.int64)
        hist = np.bincount(bins, weights=weight[sel], minlength=int(2 * reach) + 2)
        k = max(round(w_exp), 1)
        smooth = np.convolve(hist, np.ones(k), mode="same")
        out = []
        min_votes = 0.012 / m_per_px * 0.25  # ≈ 1.2 cm of a quarter-resolution column
        h, w = frame.depth.shape
        for _ in range(2):
            peak = int(np.argmax(smooth))
            if smooth[peak] < min_votes:
                break
            centre = peak + 0.5 - reach
            lo_, hi_ = peak - int(2 * w_exp) - 1, peak + int(2 * w_exp) + 2
            smooth[max(lo_, 0): max(hi_, 0)] = 0.0
            band = sel.copy()
            band[sel] = np.abs(across[sel] - centre) <= max(0.75 * w_exp, 2.0)
            if band.sum() < 4:
                continue
            # Full-resolution pixels of the band's half-resolution pixels.
            bu = np.concatenate([2 * (uu[band] + u0) + du for du in (0, 1, 0, 1)])
            bv = np.concatenate([2 * (vv[band] + v0) + dv for dv in (0, 0, 1, 1)])
            ok = (bu < w) & (bv < h)
            bu, bv = bu[ok], bv[ok]
            line = loc.peduncle_line_pixels(bu, bv, up, max_gap_px=0.012 / m_per_px)
            if line is None:
                continue
            line, cane = self._cane_junction(frame, line, z_axis, bunch_union)
            if line is None:
                continue
            full = np.zeros((h, w), dtype=bool)
            full[line.pixels[:, 0], line.pixels[:, 1]] = True
            feats = self._peduncle_features(frame, geo, line, float(weight[band].mean()),
                                            m_per_px, cane)
            out.append(PeduncleCandidate(full, line, feats))
        return out

    @staticmethod
    def _cane_junction(frame: RgbdFrame, line: loc.PeduncleLine, z_axis: float,
                       bunch_union: NDArray[np.bool_]
                       ) -> tuple[loc.PeduncleLine | None,
                                  tuple[float, float, float, float]]:
        """The line trimmed at the cane it hangs from, and (junction found, overshoot m, cane
        on both sides, sine of the crossing angle).

        Close up (within :data:`~vendemmia.perception.junction.MAX_RANGE`), the peduncle's
        top end is where its surface ends in depth minus its rounded end, and the junction is
        "found" when what lies above that end is behind the peduncle. Farther, it is where a
        cane-like line crosses it, or, when the peduncle's column clearly goes on above the
        cane's band, that column's top minus the peduncle's rounded end; without a cane, the
        walked top minus the rounded end (and the candidate fails the score's gate)."""
        v, u = line.pixels[:, 0], line.pixels[:, 1]
        z = frame.depth[v, u]
        z = z[(z > z_axis - 0.1) & (z < z_axis + 0.08)]
        z_ped = float(np.median(z)) if len(z) >= 8 else z_axis
        m_per_px = max(z_ped, 0.05) / frame.intrinsics.fx
        a_top = float((line.top - line.bottom) @ line.direction)
        cross = loc.cane_crossing(frame, line, z_ped, exclude=bunch_union)
        seen = depth_junction(frame, line, z_ped)
        if seen is not None:
            # Close up, depth shows where the peduncle's surface ends (the cane lies behind
            # it): the top end, whatever the image's cane crossing says.
            top = seen.along - loc.PEDUNCLE_RADIUS / m_per_px
            over = (a_top - top) * m_per_px
            both, sine = (float(cross.both_sides), cross.sine) if cross is not None \
                else (0.0, 0.0)
            return (loc.trim_line(line, top, seen.pixels),
                    (float(seen.behind), float(np.clip(over, -0.02, 0.08)), both, sine))
        if cross is not None and 0.02 / m_per_px < cross.along <= a_top + 0.01 / m_per_px:
            if cross.column_top is not None:
                # The peduncle goes on above the cane's band: its own top end is the junction.
                top = cross.column_top - loc.PEDUNCLE_RADIUS / m_per_px
                over = (top - cross.along) * m_per_px
                return (loc.trim_line(line, top, cross.column_pixels),
                        (1.0, float(np.clip(over, -0.02, 0.08)), float(cross.both_sides),
                         cross.sine))
            over = (a_top - cross.along) * m_per_px
            return (loc.trim_line(line, cross.along),
                    (1.0, float(np.clip(over, -0.02, 0.08)), float(cross.both_sides),
                     cross.sine))
        return (loc.trim_line(line, a_top - loc.PEDUNCLE_RADIUS / m_per_px),
                (0.0, 0.0, 0.0, 0.0))

    def _peduncle_features(self, frame: RgbdFrame, geo: loc.BunchGeometry,
                           line: loc.PeduncleLine, mean_prob: float, m_per_px: float,
                           cane: tuple[float, float, float, float]) -> tuple[float, ...]:
        length = line.length_px * m_per_px
        width = line.width_px * m_per_px
        elong = line.length_px / max(line.width_px, 1.0)
        tp = geo.top_pixel
        gap = float(np.linalg.norm(line.bottom - tp)) * m_per_px if np.isfinite(tp).all() \
            else 0.3
        up = loc.image_up(frame, geo.estimate.top)
        tilt = 1.0 - float(abs(line.direction @ up))
        depth_cp, valid = loc.depth_cut_point(frame, line, 0.5)
        geo_cp = loc.geometric_cut_point(frame, line, geo, 0.5)
        v, u = line.pixels[:, 0], line.pixels[:, 1]
        z = frame.depth[v, u]
        z = z[z > 0]
        offset = abs(float(np.median(z)) - geo.axis_depth_top) if len(z) else 0.3
        if depth_cp is not None and geo_cp is not None:
            est_gap = float(np.linalg.norm(depth_cp.position - geo_cp.position))
        else:
            est_gap = 0.15
        rise = float((line.top - tp) @ up) * m_per_px if np.isfinite(tp).all() else 0.0
        return (float(mean_prob), min(length, 0.3), min(width, 0.1), min(elong, 60.0),
                min(gap, 0.3), tilt, valid, min(offset, 0.3), min(est_gap, 0.15),
                float(np.log(max(len(line.pixels), 1))), float(np.clip(rise, -0.1, 0.3)),
                *cane)

    # ------------------------------------------------------------------ interface

    def detect(self, frame: RgbdFrame) -> list[Detection]:
        """Bunch and peduncle detections (every candidate, with calibrated scores)."""
        frame = check_frame(frame)
        prob, depth = self.bunch_probability(frame)
        masks = self._bunch_masks(frame, prob, depth)
        union = np.zeros(prob.shape[:2], dtype=bool)
        for m in masks:
            union |= m[::2, ::2][: union.shape[0], : union.shape[1]]
        out: list[Detection] = []
        for m in masks:
            bbox = mask_bbox(m)
            geo = loc.bunch_geometry(frame, m, 0.0, bbox=bbox)
            feats = self._bunch_features(frame, m, prob, geo, bbox)
            score = float(self.bunch_score(feats))
            parent = len(out)
            out.append(Detection(BUNCH, m, score, bbox, -1, feats))
            if geo is None:
                continue
            for cand in self.peduncle_candidates(frame, geo, prob, depth, union):
                ps = (float(self.peduncle_score(cand.features))
                      if peduncle_gate(cand.features) else 0.0)
                pv, pu = cand.line.pixels[:, 0], cand.line.pixels[:, 1]
                pb = (int(pu.min()), int(pv.min()), int(pu.max()), int(pv.max()))
                out.append(Detection(PEDUNCLE, cand.mask, ps, pb, parent, cand.features))
        return out

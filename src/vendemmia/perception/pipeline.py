"""The perception pipeline: detect, localise, decide per bunch, fuse views.

``Perception.perceive(frame)`` runs the detector on one RGB-D frame, keeps detections with a
score ≥ ``min_score`` (0.9 by default, as in the paper), localises every bunch in the world
and, for its confident peduncles, the cut point (depth and geometric estimates fused). When
several peduncles are found for one bunch, the one joined to the cane (the highest top end)
gives the cut point. Every bunch gets a status:

- ``CUT_POINT``: a confident cut point;
- ``PEDUNCLE_PREDICTED``: no confident peduncle; ``predicted`` says where it should be, to
  bring a wrist camera close for a second look;
- ``NO_CUT_POINT``: no confident peduncle although the view looked at the predicted peduncle
  from close range (≤ ``close_look_distance``): the second look failed too.

``Perception.fuse(results)`` merges the results of several views (head, wrists): bunches are
associated by position, their confident cut points fused; a bunch is ``NO_CUT_POINT`` when
no view gave a cut point and some view (even one that did not see the bunch at all, e.g.
because a leaf filled it) looked at its predicted peduncle from close range.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from vendemmia.camera import RgbdFrame
from vendemmia.errors import InputError
from vendemmia.perception import localisation as loc
from vendemmia.perception.detector import Detector, check_detector, check_frame
from vendemmia.perception.multiview import associate, fuse_bunches, fuse_view_cut_points
from vendemmia.perception.prior import predict_peduncle
from vendemmia.perception.types import (
    BUNCH,
    PEDUNCLE,
    BunchPerception,
    BunchStatus,
    Detection,
    PeduncleEstimate,
    PerceptionResult,
    PredictedPeduncle,
    ViewInfo,
)
from vendemmia.validation import as_positive


def _check_score(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(name, f"expected a number, got {type(value).__name__}") from exc
    if not 0.0 <= v <= 1.0:
        raise InputError(name, f"must be in [0, 1], got {value!r}")
    return v


class Perception:
    """Bunches, peduncles and cut points from RGB-D frames (see module docstring).

    Args:
        detector: any :class:`~vendemmia.perception.detector.Detector`; default the classical
            :class:`~vendemmia.perception.colour_detector.ColourDetector`.
        min_score: detections below this calibrated score are not trusted.
        close_look_distance: m; a view whose camera is within this distance of a bunch's
            predicted peduncle (and has it in its image) counts as the "second look".
    """

    def __init__(self, detector: Detector | None = None, min_score: float = 0.9,
                 close_look_distance: float = 0.5) -> None:
        if detector is None:
            from vendemmia.perception.colour_detector import ColourDetector

            detector = ColourDetector()
        self.detector = check_detector(detector)
        self.min_score = _check_score("min_score", min_score)
        self.close_look_distance = as_positive("close_look_distance", close_look_distance)

    # ------------------------------------------------------------------ one view

    def perceive(self, frame: RgbdFrame) -> PerceptionResult:
        """Detect and localise in one frame (see module docstring)."""
        frame = check_frame(frame)
        start = time.perf_counter()
        detections = list(self.detector.detect(frame))
        for d in detections:
            if not isinstance(d, Detection) or d.mask.shape != frame.depth.shape:
                raise InputError("detector", "detect() must return Detections of the frame's "
                                             "size")
        view = ViewInfo(frame.name, frame.intrinsics, frame.camera_to_world.copy(), frame.time)
        parents = self._parents(detections)
        bunches = []
        for i, det in enumerate(detections):
            if det.kind != BUNCH or det.score < self.min_score:
                continue
            geo = loc.bunch_geometry(frame, det.mask, det.score, bbox=det.bbox)
            if geo is None:
                continue
            # Localise the confident peduncles (or, without one, the best candidate, for
            # information): the others cannot give a cut point.
            mine = [j for j, p in enumerate(parents) if p == i and detections[j].score > 0.0]
            confident = [j for j in mine if detections[j].score >= self.min_score]
            if not confident and mine:
                confident = [max(mine, key=lambda j: detections[j].score)]
            peduncles = [self._peduncle(frame, detections[j], geo) for j in confident]
            peduncles = [p for p in peduncles if p is not None]
            bunches.append(self._decide(geo.estimate, peduncles, [view]))
        bunches.sort(key=lambda b: b.bunch.distance)
        return PerceptionResult(tuple(bunches), tuple(detections), (view,),
                                time.perf_counter() - start)

    @staticmethod
    def _parents(detections: list[Detection]) -> list[int]:
        """The bunch index of every peduncle (its own, or the bunch whose top is nearest)."""
        bunch_idx = [i for i, d in enumerate(detections) if d.kind == BUNCH]
        out = []
        for d in detections:
            if d.kind != PEDUNCLE:
                out.append(-1)
            elif 0 <= d.parent < len(detections) and detections[d.parent].kind == BUNCH:
                out.append(d.parent)
            elif bunch_idx:
                u0, _, u1, v1 = d.bbox
                bottom = np.array([0.5 * (u0 + u1), v1])
                tops = [np.array([0.5 * (b.bbox[0] + b.bbox[2]), b.bbox[1]])
                        for b in (detections[i] for i in bunch_idx)]
                out.append(bunch_idx[int(np.argmin([np.linalg.norm(bottom - t)
                                                    for t in tops]))])
            else:
                out.append(-1)
        return out

    def _peduncle(self, frame: RgbdFrame, det: Detection, geo: loc.BunchGeometry
                  ) -> PeduncleEstimate | None:
        up = loc.image_up(frame, geo.estimate.top)
        gap = 0.012 * frame.intrinsics.fx / max(geo.axis_depth_top, 0.05)
        line = loc.peduncle_line(det.mask, up, gap, bbox=det.bbox)
        if line is None:
            return None
        depth_cp, valid = loc.depth_cut_point(frame, line, det.score)
        geo_cp = loc.geometric_cut_point(frame, line, geo, det.score)
        estimates = [c for c in (depth_cp, geo_cp) if c is not None]
        if not estimates:
            return None
        fused = loc.fuse_cut_points(estimates, det.score) if len(estimates) > 1 \
            else estimates[0]
        z = geo.axis_depth_top
        top = frame.pixel_to_world([line.top[0]], [line.top[1]], [z])[0]
        bottom = frame.pixel_to_world([line.bottom[0]], [line.bottom[1]], [z])[0]
        return PeduncleEstimate(top, bottom, fused, depth_cp, geo_cp, det.score, det.mask,
                                len(line.pixels), valid)

    def _close_look(self, predicted: PredictedPeduncle, views: Sequence[ViewInfo]) -> bool:
        for v in views:
            inside, z = v.sees(predicted.cut_point, margin_px=20.0)
            dist = float(np.linalg.norm(predicted.cut_point - v.camera_to_world[:3, 3]))
            if inside and z > 0.0 and dist <= self.close_look_distance:
                return True
        return False

    def _decide(self, bunch, peduncles: list[PeduncleEstimate], views: Sequence[ViewInfo],
                extra_cut_points=None) -> BunchPerception:
        predicted = predict_peduncle(bunch)
        confident = [p for p in peduncles if p.score >= self.min_score]
        cut = None
        chosen = None
        if confident:
            chosen = max(confident, key=lambda p: float(p.top[2]))  # the one joined to the cane
            cut = chosen.cut_point
        elif peduncles:
            chosen = max(peduncles, key=lambda p: p.score)
        if extra_cut_points:
            cut = fuse_view_cut_points(list(extra_cut_points))
        close = self._close_look(predicted, views)
        if cut is not None:
            status = BunchStatus.CUT_POINT
        elif close:
            status = BunchStatus.NO_CUT_POINT
        else:
            status = BunchStatus.PEDUNCLE_PREDICTED
        names = tuple(dict.fromkeys(n for n in bunch.view.split("+")))
        return BunchPerception(bunch, status, cut, chosen, predicted, names, close)

    # ------------------------------------------------------------------ several views

    def fuse(self, results: Sequence[PerceptionResult]) -> PerceptionResult:
        """One result per bunch from several views (see module docstring)."""
        if isinstance(results, PerceptionResult):
            results = [results]
        results = list(results)
        if not results or not all(isinstance(r, PerceptionResult) for r in results):
            raise InputError("results", "expected a non-empty sequence of PerceptionResult")
        views = tuple(v for r in results for v in r.views)
        groups = associate([list(r.bunches) for r in results])
        out = []
        for g in groups:
            bunch = fuse_bunches([m.bunch for m in g])
            cuts = [m.cut_point for m in g if m.cut_point is not None]
            peds = [m.peduncle for m in g if m.peduncle is not None]
            out.append(self._decide(bunch, peds, views, cuts))
        out.sort(key=lambda b: b.bunch.distance)
        return PerceptionResult(tuple(out), (), views, sum(r.elapsed for r in results))

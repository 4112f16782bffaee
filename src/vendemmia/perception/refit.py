"""Refitting perception's fitted constants on generated scenes: the detection scores'
calibration (:mod:`vendemmia.perception.score`) and the pixel model's weights
(:mod:`vendemmia.perception.pixel_model`).

Like :mod:`vendemmia.perception.evaluation`, whose views and matching it uses, it reads the
simulated world only to set up views and to label them; the fitted perception sees nothing but
the rendered frames.
"""

from __future__ import annotations

import numpy as np

from vendemmia.perception.evaluation import (
    CUT_TOLERANCE,
    _Frame,
    _gt_instance,
    _scene,
    _sim_module,
    head_view,
    labelled_views,
    wrist_view,
)
from vendemmia.perception.pipeline import Perception
from vendemmia.perception.types import BUNCH

SIDE_AZIMUTHS = (np.radians(50.0), -np.radians(50.0))  # calibration's extra wrist views
SIDE_ELEVATION = np.radians(-8.0)


def collect_calibration_data(seeds=None) -> dict[str, np.ndarray]:
    """Detection features and outcomes on the calibration seeds (head and wrist views: the
    scene's wrist view and the target's side views from both sides, :func:`_side_frames`).

    Bunch outcome: IoU ≥ 0.5 with a true bunch; peduncle outcome: its cut point within 3 cm
    of its bunch's true cut point.
    """
    from vendemmia.perception import localisation as loc
    from vendemmia.perception.score import CALIBRATION_SEEDS

    simulation, _, names = _sim_module()
    seeds = list(CALIBRATION_SEEDS if seeds is None else seeds)
    perception = Perception(min_score=0.0)
    sim = simulation.VineyardSim()
    bx, by, px, py = [], [], [], []
    try:
        for s in seeds:
            sim.reset(names[s % len(names)], s)
            frames = _scene(sim, perception)
            for fr in frames + _side_frames(sim, perception, frames[0]):
                dets = list(fr.result.detections)
                seg, truth = fr.seg, fr.truth
                geos = {}
                for i, d in enumerate(dets):
                    if d.kind != BUNCH:
                        continue
                    g = _gt_instance(seg, d.mask)
                    ok = 0
                    if g >= 0:
                        gm = (seg.category == 1) & (seg.instance == g)
                        ok = int((d.mask & gm).sum() / max((d.mask | gm).sum(), 1) >= 0.5)
                    bx.append(d.features)
                    by.append(ok)
                    geos[i] = (loc.bunch_geometry(fr.frame, d.mask, d.score, bbox=d.bbox), g)
                for d in dets:
                    if d.kind == BUNCH or d.parent not in geos:
                        continue
                    geo, g = geos[d.parent]
                    if geo is None:
                        continue
                    pe = perception._peduncle(fr.frame, d, geo)
                    ok = 0
                    if pe is not None and g >= 0:
                        err = float(np.linalg.norm(pe.cut_point.position
                                                   - truth.bunches[g].cut_point))
                        ok = int(err <= CUT_TOLERANCE)
                    px.append(d.features)
                    py.append(ok)
    finally:
        sim.close()
    return {"bunch_x": np.asarray(bx), "bunch_y": np.asarray(by),
            "peduncle_x": np.asarray(px), "peduncle_y": np.asarray(py)}


def _side_frames(sim, perception: Perception, head: _Frame) -> list[_Frame]:
    """Wrist views of the target from both sides (``SIDE_AZIMUTHS`` from the head's line of
    sight, ``SIDE_ELEVATION``), at ``WRIST_DISTANCE`` from its peduncle as the head's
    perception predicts it: the views a second look takes without knowing where the leaf
    is."""
    target = head.truth.target
    mine = [bp for bp in head.result.bunches if _gt_instance(head.seg, bp.bunch.mask) == target]
    if not mine:
        return []
    bp = mine[0]
    point = bp.cut_point.position if bp.cut_point is not None else bp.predicted.position
    eye = head.frame.camera_to_world[:3, 3]
    toward = np.array([eye[0] - point[0], eye[1] - point[1], 0.0])
    toward /= max(float(np.linalg.norm(toward)), 1e-9)
    q_head = head_view(sim)
    out = []
    for azimuth in SIDE_AZIMUTHS:
        c, s = np.cos(azimuth), np.sin(azimuth)
        d = np.array([c * toward[0] - s * toward[1], s * toward[0] + c * toward[1], 0.0])
        d = np.cos(SIDE_ELEVATION) * d + np.array([0.0, 0.0, np.sin(SIDE_ELEVATION)])
        placed = wrist_view(sim, q_head, point + np.array([0.0, 0.0, 0.01]), d)
        if placed is None:
            continue
        sim.set_joint_positions(placed[0])
        frame = sim.render(placed[1])
        out.append(_Frame(frame, sim.render_segmentation(placed[1]), sim.ground_truth(),
                          perception.perceive(frame)))
    sim.set_joint_positions(q_head)
    return out


def refit_score_calibration(seeds=None, data: dict | None = None) -> dict[str, dict]:
    """Refit the score calibrations (on ``data`` from :func:`collect_calibration_data` if
    given); returns the constants to paste into ``score.py``. The peduncle score is made
    conservative (:func:`~vendemmia.perception.score.conservative`)."""
    from vendemmia.perception.score import (
        BUNCH_FEATURES,
        PEDUNCLE_FEATURES,
        conservative,
        fit_logistic,
        peduncle_gate,
    )

    if data is None:
        data = collect_calibration_data(seeds)
    bunch = fit_logistic(BUNCH_FEATURES, data["bunch_x"], data["bunch_y"])
    gate = peduncle_gate(data["peduncle_x"])
    ped = fit_logistic(PEDUNCLE_FEATURES, data["peduncle_x"][gate], data["peduncle_y"][gate],
                       l2=3.0)
    ped = conservative(ped, data["peduncle_x"][gate], data["peduncle_y"][gate])
    return {"BUNCH_CALIBRATION": bunch.as_dict(), "PEDUNCLE_CALIBRATION": ped.as_dict()}


def collect_pixel_samples(seeds=range(10000, 10040), rng_seed: int = 0
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Pixel features and classes (0 other, 1 bunch, 2 peduncle) of rendered views.

    Per view: half-resolution samples of every class (window 5) and full-resolution samples
    near the peduncles (window 9), as the detector uses them.
    """
    import cv2

    from vendemmia.perception.pixel_model import pixel_features

    simulation, _, names = _sim_module()
    rng = np.random.default_rng(rng_seed)
    sim = simulation.VineyardSim()
    xs, ys = [], []
    try:
        for s in seeds:
            sim.reset(names[s % len(names)], s)
            gt = sim.ground_truth()
            b = gt.bunches[int(rng.integers(len(gt.bunches)))]
            for f, seg in labelled_views(sim, b, float(rng.uniform(0.25, 0.4))):
                lab = np.zeros(seg.category.shape, np.uint8)
                lab[seg.category == 1] = 1
                lab[seg.category == 2] = 2
                small = cv2.resize(f.rgb, (320, 240), interpolation=cv2.INTER_AREA)
                fs = pixel_features(small, 5).reshape(-1, 9)
                ls = cv2.resize(lab, (320, 240), interpolation=cv2.INTER_NEAREST).ravel()
                ff = pixel_features(f.rgb, 9).reshape(-1, 9)
                lf = lab.ravel()
                near = cv2.dilate((lab == 2).astype(np.uint8), np.ones((61, 61), np.uint8))
                near = near.ravel() > 0
                for feats, labels, cls, n, where in (
                    (fs, ls, 0, 3000, None), (fs, ls, 1, 1500, None), (fs, ls, 2, 600, None),
                    (ff, lf, 0, 1500, near), (ff, lf, 2, 600, None),
                ):
                    sel = labels == cls
                    if where is not None:
                        sel &= where
                    idx = np.flatnonzero(sel)
                    if idx.size:
                        pick = rng.choice(idx, min(n, idx.size), replace=False)
                        xs.append(feats[pick])
                        ys.append(np.full(pick.size, cls))
    finally:
        sim.close()
    return np.concatenate(xs), np.concatenate(ys)


def refit_pixel_model(seeds=range(10000, 10040), epochs: int = 600) -> dict[str, list]:
    """Refit the pixel model; returns the constants to paste into ``pixel_model.py``."""
    from vendemmia.perception.pixel_model import fit_pixel_model

    x, y = collect_pixel_samples(seeds)
    rng = np.random.default_rng(1)
    keep = rng.permutation(len(y))[: int(0.8 * len(y))]
    model = fit_pixel_model(x[keep], y[keep], epochs=epochs, class_weights=(1.0, 2.0, 4.0))
    return model.to_lists()

"""Evaluation of perception on generated scenes (``vendemmia eval perception``).

This is the only perception module that uses the simulated world, and only to *set up* views
and to *score* the outputs: the perception itself sees nothing but the rendered frames.

For scene ``i`` (scenario ``SCENARIO_NAMES[i % 5]``, seed ``seed + i``):

1. the head looks at the target bunch and takes a frame; perception runs on it;
2. a wrist camera is brought ≈ 0.3 m from where *perception* puts the target's peduncle (its
   cut point if it has one, else its predicted location), looking at it, from the direction
   the scenario provides (``BunchSpec.wrist_view_dir``: toward the robot, or for a "wrist"
   bunch the side view that clears its occluding leaf); perception runs on that frame;
3. the two results are fused.

Scoring against the simulator's segmentation and ground truth:

- bunch detection: confident detections (score ≥ 0.9) matched one-to-one to true visible
  bunch masks (≥ ``MIN_BUNCH_PIXELS`` pixels) at mask IoU ≥ 0.5; detections of smaller
  slivers are ignored (neither true nor false);
- peduncle detection: a bunch's confident cut point is a true positive when within
  ``CUT_TOLERANCE`` (3 cm) of the true cut point; recall over the true peduncles with at
  least ``MIN_PEDUNCLE_PIXELS`` visible pixels;
- cut-point error (median, p90, RMSE) by camera distance band (< 0.5 m, 0.5–1 m), and the
  false-confident rate: confident cut points with an error > 3 cm over all confident cut
  points;
- hidden peduncles: the fused outcome of every target bunch whose peduncle segmentation shows
  hidden from the head (< 10 % visible) and that no view gave a cut point within 3 cm:
  "no cut point" expected, never a confident wrong one;
- time: the median ``perceive`` time per frame (single-threaded OpenCV).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from vendemmia.errors import InputError
from vendemmia.perception.pipeline import Perception
from vendemmia.perception.types import BUNCH, PerceptionResult

MIN_BUNCH_PIXELS = 500
MIN_PEDUNCLE_PIXELS = 40
CUT_TOLERANCE = 0.03
WRIST_DISTANCE = 0.3
BANDS = (("lt_0.5m", 0.0, 0.5), ("0.5_1m", 0.5, 1.0))


@dataclass
class _Frame:
    """One evaluated view: what perception returned and what was true."""

    frame: object
    seg: object
    truth: object
    result: PerceptionResult


def _sim_module():
    os.environ.setdefault("MUJOCO_GL", "egl")
    from vendemmia.world import reach, simulation
    from vendemmia.world.scenario import SCENARIO_NAMES

    return simulation, reach, SCENARIO_NAMES


def head_view(sim) -> np.ndarray:
    """Joint positions with the head looking at the target bunch (scene set-up only)."""
    _, reach, _ = _sim_module()
    gt = sim.ground_truth()
    return reach.head_look_at(sim.model, sim.data, sim.state().q, gt.target_bunch.center)


def wrist_view(sim, q: np.ndarray, point: np.ndarray, direction: np.ndarray,
               distance: float = WRIST_DISTANCE) -> tuple[np.ndarray, str] | None:
    """Joint positions placing a wrist camera ``distance`` from ``point`` along
    ``direction``, looking at it (right arm first); None if neither arm reaches."""
    _, reach, _ = _sim_module()
    eye = np.asarray(point, dtype=float) + distance * np.asarray(direction, dtype=float)
    for arm in ("right", "left"):
        qq, pos_err, rot_err = reach.wrist_camera_view(sim.model, sim.data, q, arm, eye, point)
        if pos_err < 0.01 and rot_err < 0.1:
            return qq, f"{arm}_wrist_camera"
    return None


def labelled_views(sim, bunch, distance: float = WRIST_DISTANCE) -> list:
    """The head camera's frame, looking at the target bunch, and a wrist camera's frame of
    ``bunch`` (a ground-truth bunch) from ``distance`` along its wrist-view direction when an
    arm reaches there: ``[(frame, segmentation), ...]``, rendered in that order (scene
    set-up only: the joints are placed)."""
    q = head_view(sim)
    views = [(q, "head_camera")]
    placed = wrist_view(sim, q, bunch.peduncle.mean(axis=0),
                        sim.spec.bunches[bunch.index].wrist_view_dir, distance)
    if placed is not None:
        views.append(placed)
    out = []
    for joints, camera in views:
        sim.set_joint_positions(joints)
        out.append((sim.render(camera), sim.render_segmentation(camera)))
    return out


def _gt_instance(seg, mask: np.ndarray) -> int:
    """The true bunch most of ``mask``'s bunch pixels belong to (−1 if none)."""
    inst = seg.instance[mask & (seg.category == 1)]
    if inst.size == 0:
        return -1
    values, counts = np.unique(inst, return_counts=True)
    return int(values[np.argmax(counts)])


def match_bunches(seg, detections, min_score: float = 0.9) -> dict[str, object]:
    """Match confident bunch detections to true bunch masks at IoU ≥ 0.5."""
    bunch_px = seg.category == 1
    ids, counts = np.unique(seg.instance[bunch_px], return_counts=True)
    counted = {int(i) for i, c in zip(ids, counts, strict=True) if c >= MIN_BUNCH_PIXELS}
    ignored = {int(i) for i, c in zip(ids, counts, strict=True) if c < MIN_BUNCH_PIXELS}
    dets = [d for d in detections if d.kind == BUNCH and d.score >= min_score]
    pairs = []
    for di, d in enumerate(dets):
        for g in counted | ignored:
            gm = bunch_px & (seg.instance == g)
            inter = int((d.mask & gm).sum())
            if inter == 0:
                continue
            iou = inter / int((d.mask | gm).sum())
            pairs.append((iou, di, g))
    pairs.sort(reverse=True)
    used_d: set[int] = set()
    used_g: set[int] = set()
    tp = 0
    ignored_hits = 0
    ious = []
    for iou, di, g in pairs:
        if iou < 0.5 or di in used_d or g in used_g:
            continue
        used_d.add(di)
        used_g.add(g)
        if g in counted:
            tp += 1
            ious.append(iou)
        else:
            ignored_hits += 1
    fp = len(dets) - tp - ignored_hits
    fn = len(counted) - len(used_g & counted)
    return {"tp": tp, "fp": fp, "fn": fn, "ious": ious}


def _band(distance: float) -> str | None:
    for name, lo, hi in BANDS:
        if lo <= distance < hi:
            return name
    return None


def _stats(errors: list[float]) -> dict[str, float | None]:
    if not errors:
        return {"n": 0, "median_m": None, "p90_m": None, "rmse_m": None}
    e = np.asarray(errors)
    return {"n": len(e), "median_m": float(np.median(e)), "p90_m": float(np.percentile(e, 90)),
            "rmse_m": float(np.sqrt(np.mean(e**2)))}


def _ratio(a: float, b: float) -> float | None:
    return float(a / b) if b > 0 else None


def _score_frame(fr: _Frame, acc: dict) -> None:
    m = match_bunches(fr.seg, fr.result.detections)
    for k in ("tp", "fp", "fn"):
        acc["bunch"][k] += m[k]
    acc["ious"].extend(m["ious"])
    truth = fr.truth
    cam = fr.frame.camera_to_world[:3, 3]
    visible_ped = set()
    for b in truth.bunches:
        if int((fr.seg.category == 2)[fr.seg.instance == b.index].sum()) >= MIN_PEDUNCLE_PIXELS:
            visible_ped.add(b.index)
    acc["ped_visible"] += len(visible_ped)
    found = set()
    for bp in fr.result.bunches:
        if bp.cut_point is None:
            continue
        g = _gt_instance(fr.seg, bp.bunch.mask)
        if g < 0:
            err = float(min(np.linalg.norm(bp.cut_point.position - b.cut_point)
                            for b in truth.bunches))
        else:
            err = float(np.linalg.norm(bp.cut_point.position - truth.bunches[g].cut_point))
        acc["confident"] += 1
        if err > CUT_TOLERANCE:
            acc["false_confident"] += 1
        else:
            acc["ped_tp"] += 1
            if g in visible_ped:
                found.add(g)
        dist = float(np.linalg.norm(truth.bunches[g].cut_point - cam)) if g >= 0 else 9.9
        band = _band(dist)
        if band is not None:
            acc["errors"][band].append(err)
        acc["errors_view"][fr.frame.name.split("_")[0]].append(err)
    acc["ped_found"] += len(found)
    acc["ms"].append(1000.0 * fr.result.elapsed)


def evaluate_perception(scenes: int = 50, seed: int = 0, detector=None, world=None) -> dict:
    """Run perception on ``scenes`` generated scenes from ``seed`` (see module docstring),
    with ``detector`` (default :class:`~vendemmia.perception.pipeline.Perception`'s), in a
    world of configuration ``world`` (a ``WorldConfig``; default the world's default, e.g.
    ``WorldConfig.vineyard()`` for the vineyard's look and stereo depth)."""
    if isinstance(scenes, bool) or not isinstance(scenes, (int, np.integer)) or scenes < 1:
        raise InputError("scenes", f"must be a positive integer, got {scenes!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("seed", f"must be an integer >= 0, got {seed!r}")
    import cv2

    simulation, _, names = _sim_module()
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    perception = Perception(detector)
    acc: dict = {"bunch": {"tp": 0, "fp": 0, "fn": 0}, "ious": [], "ped_visible": 0,
                 "ped_found": 0, "ped_tp": 0, "confident": 0, "false_confident": 0,
                 "errors": {b[0]: [] for b in BANDS},
                 "errors_view": {"head": [], "left": [], "right": []}, "ms": [],
                 "hidden": 0, "hidden_no_cut": 0, "hidden_confident_wrong": 0,
                 "wrist_views": 0, "fused_errors": []}
    sim = simulation.VineyardSim(world)
    start = time.perf_counter()
    try:
        for i in range(int(scenes)):
            scenario = names[i % len(names)]
            sim.reset(scenario, int(seed) + i)
            frames = _scene(sim, perception)
            for fr in frames:
                _score_frame(fr, acc)
            _score_fused(sim, perception, frames, acc, simulation)
    finally:
        sim.close()
        cv2.setNumThreads(threads)
    return _figures(acc, int(scenes), int(seed), time.perf_counter() - start)


def _scene(sim, perception: Perception) -> list[_Frame]:
    q_head = head_view(sim)
    sim.set_joint_positions(q_head)
    frames = []
    frame = sim.render("head_camera")
    seg = sim.render_segmentation("head_camera")
    truth = sim.ground_truth()
    result = perception.perceive(frame)
    frames.append(_Frame(frame, seg, truth, result))
    # The wrist look at the target, where perception puts its peduncle.
    target = truth.target
    mine = None
    for bp in result.bunches:
        if _gt_instance(seg, bp.bunch.mask) == target:
            mine = bp
            break
    if mine is None:
        return frames
    point = mine.cut_point.position if mine.cut_point is not None else mine.predicted.position
    direction = sim.spec.bunches[target].wrist_view_dir
    placed = wrist_view(sim, q_head, point, direction)
    if placed is None:
        return frames
    q, camera = placed
    sim.set_joint_positions(q)
    frame = sim.render(camera)
    seg = sim.render_segmentation(camera)
    frames.append(_Frame(frame, seg, sim.ground_truth(), perception.perceive(frame)))
    sim.set_joint_positions(q_head)
    return frames


def _score_fused(sim, perception: Perception, frames: list[_Frame], acc: dict,
                 simulation) -> None:
    if len(frames) > 1:
        acc["wrist_views"] += 1
    fused = perception.fuse([f.result for f in frames])
    truth = frames[0].truth
    target = truth.target_bunch
    fraction, _ = simulation.peduncle_visibility(sim, "head_camera", target.index)
    # Nearest fused bunch to the target.
    best, dist = None, np.inf
    for bp in fused.bunches:
        d = float(np.linalg.norm(bp.bunch.centroid - target.center))
        if d < dist:
            best, dist = bp, d
    if best is not None and dist < 0.08 and best.cut_point is not None:
        acc["fused_errors"].append(float(np.linalg.norm(best.cut_point.position
                                                        - target.cut_point)))
    if target.case == "occluded" and fraction < 0.1:
        acc["hidden"] += 1
        if best is None or dist >= 0.08 or best.cut_point is None:
            acc["hidden_no_cut"] += 1
        elif float(np.linalg.norm(best.cut_point.position - target.cut_point)) > CUT_TOLERANCE:
            acc["hidden_confident_wrong"] += 1


def _figures(acc: dict, scenes: int, seed: int, seconds: float) -> dict:
    b = acc["bunch"]
    precision = _ratio(b["tp"], b["tp"] + b["fp"])
    recall = _ratio(b["tp"], b["tp"] + b["fn"])
    f1 = (2 * precision * recall / (precision + recall)
          if precision is not None and recall is not None and precision + recall > 0 else None)
    within = acc["errors"]["lt_0.5m"] + acc["errors"]["0.5_1m"]
    st = _stats(within)
    ms = acc["ms"]
    return {
        "scenes": scenes,
        "seed": seed,
        "frames": len(ms),
        "wrist_views": acc["wrist_views"],
        "bunch_precision": precision,
        "bunch_recall": recall,
        "bunch_f1": f1,
        "bunch_tp": b["tp"], "bunch_fp": b["fp"], "bunch_fn": b["fn"],
        "bunch_mean_iou": float(np.mean(acc["ious"])) if acc["ious"] else None,
        "peduncle_precision": _ratio(acc["ped_tp"], acc["confident"]),
        "peduncle_recall": _ratio(acc["ped_found"], acc["ped_visible"]),
        "peduncle_visible": acc["ped_visible"],
        "confident_cut_points": acc["confident"],
        "cut_point_rmse_m": st["rmse_m"],
        "cut_point_median_m": st["median_m"],
        "cut_point_p90_m": st["p90_m"],
        "cut_point_by_band": {k: _stats(v) for k, v in acc["errors"].items()},
        "cut_point_by_view": {k: _stats(v) for k, v in acc["errors_view"].items() if v},
        "fused_target_cut_point": _stats(acc["fused_errors"]),
        "false_confident_rate": _ratio(acc["false_confident"], acc["confident"]),
        "false_confident": acc["false_confident"],
        "hidden_targets": acc["hidden"],
        "hidden_no_cut_point": acc["hidden_no_cut"],
        "hidden_confident_wrong": acc["hidden_confident_wrong"],
        "frame_ms_median": float(np.median(ms)) if ms else None,
        "frame_ms_p90": float(np.percentile(ms, 90)) if ms else None,
        "seconds": seconds,
    }


def _fmt(x: object, unit: str = "", scale: float = 1.0, digits: int = 3) -> str:
    if x is None:
        return "n/a"
    return f"{float(x) * scale:.{digits}f}{unit}"


def format_evaluation(figures: dict) -> str:
    """A readable summary of :func:`evaluate_perception`'s figures."""
    f = figures
    lines = [
        f"perception on {f['scenes']} scenes (seed {f['seed']}): {f['frames']} frames "
        f"({f['wrist_views']} wrist views at {WRIST_DISTANCE} m)",
        f"  bunches   precision {_fmt(f['bunch_precision'])}  recall {_fmt(f['bunch_recall'])}"
        f"  F1 {_fmt(f['bunch_f1'])}  (IoU 0.5; tp {f['bunch_tp']} fp {f['bunch_fp']} "
        f"fn {f['bunch_fn']}; mean IoU {_fmt(f['bunch_mean_iou'])})",
        f"  peduncles precision {_fmt(f['peduncle_precision'])}  recall "
        f"{_fmt(f['peduncle_recall'])}  ({f['confident_cut_points']} confident cut points, "
        f"{f['peduncle_visible']} visible peduncles)",
        f"  cut point within 1 m: median {_fmt(f['cut_point_median_m'], ' cm', 100, 2)}  "
        f"p90 {_fmt(f['cut_point_p90_m'], ' cm', 100, 2)}  RMSE "
        f"{_fmt(f['cut_point_rmse_m'], ' cm', 100, 2)}",
    ]
    for name, s in f["cut_point_by_band"].items():
        lines.append(f"    {name:8s} n {s['n']:3d}  median {_fmt(s['median_m'], ' cm', 100, 2)}"
                     f"  p90 {_fmt(s['p90_m'], ' cm', 100, 2)}  RMSE "
                     f"{_fmt(s['rmse_m'], ' cm', 100, 2)}")
    s = f["fused_target_cut_point"]
    lines += [
        f"  fused head+wrist, target bunch: n {s['n']}  median "
        f"{_fmt(s['median_m'], ' cm', 100, 2)}  RMSE {_fmt(s['rmse_m'], ' cm', 100, 2)}",
        f"  false-confident rate (score >= 0.9, error > 3 cm): "
        f"{_fmt(f['false_confident_rate'])} ({f['false_confident']})",
        f"  hidden target peduncles: {f['hidden_targets']}, no cut point "
        f"{f['hidden_no_cut_point']}, confident wrong {f['hidden_confident_wrong']}",
        f"  time per frame: median {_fmt(f['frame_ms_median'], ' ms', 1, 1)}  p90 "
        f"{_fmt(f['frame_ms_p90'], ' ms', 1, 1)} (one OpenCV thread)",
    ]
    return "\n".join(lines)

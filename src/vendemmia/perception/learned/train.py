"""Training of the bunch network (``vendemmia train perception``; needs the ``train`` extra).

1. Data: the COCO folder's photos split by image (:func:`~vendemmia.perception.learned.data.
   fixed_split`: the fixed SHA-1 split, 17 validation, 8 calibration, 59 train), and views
   rendered from the world for the scenes of seeds ``RENDER_SEEDS`` (training) and
   ``CALIBRATION_SEEDS`` (held out), labelled by its segmentation. The evaluation's scenes
   (seeds 0–49) are not used.
2. Training: random crops (:mod:`~vendemmia.perception.learned.augment`), a photo with
   probability :data:`PHOTO_SHARE`, else a render; loss = BCE + soft Dice on the mask
   head's two maps (ignored pixels left out) + the box head's centre focal loss and GIoU
   loss (:func:`_box_loss`, on the boxes of all bunches); AdamW with a cosine schedule;
   the stem and first three blocks of the ImageNet-pretrained encoder frozen. Seeded (NumPy
   and PyTorch).
3. Export to ONNX; the scores' logistic calibration is fitted on the calibration photos
   (never trained on; the validation photos are used by nothing here) and the held-out
   renders, with the detector as shipped (ONNX Runtime, the same post-processing).

Writes into ``out``: ``bunch_net.onnx``, ``bunch_net.json`` (input width, calibration,
seed, epochs, commit, split, duration), ``bunch_net.pt`` (the PyTorch state dict, to check
the ONNX export against) and ``train_log.csv`` (loss per step).
"""

from __future__ import annotations

import csv
import json
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vendemmia.errors import InputError
from vendemmia.perception.learned import box_head as BH  # noqa: N812
from vendemmia.perception.learned import data as D  # noqa: N812
from vendemmia.perception.learned import postprocess as post
from vendemmia.perception.learned.augment import augment
from vendemmia.perception.learned.detector import MODEL_NAME, LearnedDetector, preprocess

RENDER_SEEDS = tuple(range(1000, 1060))
CALIBRATION_SEEDS = tuple(range(900, 912))
PHOTO_SHARE = 0.6
INPUT_WIDTH = 512
GIOU_WEIGHT = 5.0
STATE_NAME = "bunch_net.pt"


@dataclass
class TrainConfig:
    """Settings of :func:`train` (see module docstring).

    Attributes:
        data: the COCO folder of real photos.
        out: the output folder.
        seed: seeds NumPy's and PyTorch's generators.
        epochs: passes over the training images (photos + renders), one crop each.
        batch: crops per step; ``crop``: their side (px).
        input_width: the network input's width at inference (px, a multiple of 32): the
            scale the crops are drawn around and the exported model's.
        lr: peak learning rate; ``weight_decay``: AdamW's.
        ema_decay: the exported weights are an exponential moving average of the trained
            ones (batch-norm statistics included) with this decay per step (0: the last
            step's weights).
        threads: PyTorch threads (None: all cores).
        render_seeds, calibration_seeds: scenes rendered for training / calibration.
    """

    data: Path = Path("../shared/data/wgisd-train")
    out: Path = Path("runs/perception-train")
    seed: int = 0
    epochs: int = 130
    batch: int = 8
    crop: int = 256
    input_width: int = INPUT_WIDTH
    lr: float = 2e-3
    weight_decay: float = 1e-4
    ema_decay: float = 0.998
    threads: int | None = None
    render_seeds: tuple[int, ...] = RENDER_SEEDS
    calibration_seeds: tuple[int, ...] = CALIBRATION_SEEDS
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("epochs", "batch", "crop", "input_width"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(name, f"must be a positive integer, got {v!r}")
        for name in ("crop", "input_width"):
            if getattr(self, name) % 32:
                raise InputError(name, f"must be a multiple of 32, got {getattr(self, name)}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError("seed", f"must be an integer >= 0, got {self.seed!r}")
        if self.threads is not None and (not isinstance(self.threads, int) or self.threads < 1):
            raise InputError("threads", f"must be a positive integer, got {self.threads!r}")
        if not self.lr > 0:
            raise InputError("lr", f"must be > 0, got {self.lr!r}")
        if not 0.0 <= self.ema_decay < 1.0:
            raise InputError("ema_decay", f"must be in [0, 1), got {self.ema_decay!r}")
        self.data, self.out = Path(self.data), Path(self.out)


def _commit() -> str:
    try:
        here = Path(__file__).resolve().parent
        return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=here,
                              capture_output=True, text=True, timeout=10,
                              check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _soft_dice(prob, target):
    valid = target != D.IGNORE
    p = prob * valid
    t = (target == 1).float() * valid
    return 1.0 - (2.0 * (p * t).sum() + 1.0) / (p.sum() + t.sum() + 1.0)


def _loss(logits, fg, core):
    """BCE + soft Dice on both maps (ignored pixels out); tensors (B, 2, h, w) logits and
    (B, H, W) uint8 targets with H = 4h. Returns the loss and (total, BCE foreground, BCE
    core, Dice foreground + core) as floats."""
    import torch
    import torch.nn.functional as F  # noqa: N812

    up = F.interpolate(logits, size=fg.shape[-2:], mode="bilinear", align_corners=False)
    total = up.new_zeros(())
    parts = []
    dice = up.new_zeros(())
    for ch, target in ((0, fg), (1, core)):
        valid = target != D.IGNORE
        if not bool(valid.any()):
            parts.append(0.0)
            continue
        t = (target == 1).float()
        bce = F.binary_cross_entropy_with_logits(up[:, ch][valid], t[valid])
        dice = dice + _soft_dice(torch.sigmoid(up[:, ch]), target)
        total = total + bce
        parts.append(float(bce.detach()))
    total = total + dice
    return total, (float(total.detach()), parts[0], parts[1], float(dice.detach()))


def _batch(samples_real, samples_rendered, rng, cfg: TrainConfig):
    """Images (B, 3, crop, crop), the mask targets (B, crop, crop) and the box targets
    (:func:`~vendemmia.perception.learned.box_head.box_targets`, stacked) of one step."""
    import torch

    imgs, fgs, cores, boxes = [], [], [], []
    grid = (cfg.crop // BH.STRIDE, cfg.crop // BH.STRIDE)
    for _ in range(cfg.batch):
        pool = samples_real if (rng.random() < PHOTO_SHARE or not samples_rendered) \
            else samples_rendered
        c = augment(pool[int(rng.integers(len(pool)))], rng, cfg.crop, cfg.input_width)
        imgs.append(preprocess(c.rgb, (cfg.crop, cfg.crop)))  # as at inference
        fgs.append(c.foreground)
        cores.append(c.core)
        valid = c.valid[BH.STRIDE // 2:: BH.STRIDE, BH.STRIDE // 2:: BH.STRIDE]
        boxes.append(BH.box_targets(c.boxes, grid, c.ignored, valid))
    x = torch.from_numpy(np.concatenate(imgs))
    box_t = tuple(torch.from_numpy(np.stack([b[k] for b in boxes])) for k in range(4))
    return x, torch.from_numpy(np.stack(fgs)), torch.from_numpy(np.stack(cores)), box_t


def _box_loss(out, heat, sides, weight, heat_mask):
    """The box head's loss on (B, 5, h, w) outputs: the penalty-reduced focal loss of the
    centre heatmap (CenterNet: α = 2, β = 4, over the number of centres) plus
    :data:`GIOU_WEIGHT` × the GIoU loss of the side distances (weighted per cell, per box
    summing to 1, over the number of boxes). Returns (focal, giou) tensors."""
    import torch
    import torch.nn.functional as F  # noqa: N812

    logit = out[:, 0]
    p = torch.sigmoid(logit).clamp(1e-4, 1 - 1e-4)
    pos = (heat >= 0.999).float() * heat_mask
    neg = (1.0 - pos) * heat_mask
    log_p = F.logsigmoid(logit)
    log_q = F.logsigmoid(-logit)
    focal = -(pos * (1 - p) ** 2 * log_p + neg * (1 - heat) ** 4 * p ** 2 * log_q).sum()
    n_pos = pos.sum().clamp(min=1.0)
    d = torch.exp(out[:, 1:5].clamp(*BH.LOG_SIDE_CLIP))
    t = sides
    sel = weight > 0
    if not bool(sel.any()):
        return focal / n_pos, out.new_zeros(())
    dl, dt, dr, db = (d[:, k][sel] for k in range(4))
    tl, tt, tr, tb = (t[:, k][sel] for k in range(4))
    inter = (torch.minimum(dl, tl) + torch.minimum(dr, tr)) * \
        (torch.minimum(dt, tt) + torch.minimum(db, tb))
    union = (dl + dr) * (dt + db) + (tl + tr) * (tt + tb) - inter
    hull = (torch.maximum(dl, tl) + torch.maximum(dr, tr)) * \
        (torch.maximum(dt, tt) + torch.maximum(db, tb))
    iou = inter / union.clamp(min=1e-6)
    giou = iou - (hull - union) / hull.clamp(min=1e-6)
    w = weight[sel]
    n_box = w.sum().clamp(min=1.0)
    return focal / n_pos, (w * (1.0 - giou)).sum() / n_box


def calibration_data(detector: LearnedDetector, photos: list[D.CocoImage],
                     rendered: list[tuple[np.ndarray, np.ndarray]]
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Features and right/wrong labels of the detector's bunches on held-out photos (box
    IoU ≥ 0.5 to a true box, one to one) and renders (mask IoU ≥ 0.5 to a true bunch)."""
    from vendemmia.perception.real_evaluation import box_iou, greedy_match, mask_iou

    xs, ys = [], []
    for im in photos:
        dets = detector.bunches(D.read_rgb(im.path))
        if not dets:
            continue
        feats = np.array([d.features for d in dets])
        boxes = np.array([[d.bbox[0], d.bbox[1], d.bbox[2] + 1, d.bbox[3] + 1] for d in dets],
                         dtype=float)
        xs.append(feats)
        ys.append(greedy_match(box_iou(boxes, im.boxes), feats[:, 0]))
    for rgb, truth in rendered:
        dets = detector.bunches(rgb)
        if not dets:
            continue
        feats = np.array([d.features for d in dets])
        masks = [truth == i for i in np.unique(truth[truth > 0])]
        xs.append(feats)
        ys.append(greedy_match(mask_iou([d.mask for d in dets], masks), feats[:, 0]))
    if not xs:
        return np.zeros((0, len(detector.calibration.features))), np.zeros(0, bool)
    return np.concatenate(xs), np.concatenate(ys)


def train(cfg: TrainConfig, console=None) -> dict:
    """Train, export and calibrate (see module docstring); returns the metadata written."""
    import torch
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from vendemmia.perception.learned.network import BunchNet, export_onnx, load_pretrained_encoder

    console = console or Console()
    start = time.perf_counter()
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
        import cv2

        cv2.setNumThreads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    photos = D.load_coco(cfg.data)
    split = D.fixed_split(photos)
    train_photos, calib_photos, val_photos = (split[k] for k in ("train", "calibration",
                                                                   "validation"))
    console.print(f"photos: {len(train_photos)} train, {len(calib_photos)} calibration, "
                  f"{len(val_photos)} validation (SHA-1 split of {cfg.data})")
    real = D.coco_samples(train_photos)
    progress_cols = (TextColumn("{task.description}"), BarColumn(),
                     TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn(),
                     TimeRemainingColumn(), TextColumn("{task.fields[info]}"))
    with Progress(*progress_cols, console=console) as bar:
        task = bar.add_task("rendering scenes", total=len(cfg.render_seeds)
                            + len(cfg.calibration_seeds), info="")
        rendered = D.render_samples(list(cfg.render_seeds), lambda: bar.advance(task))
        held_out = _render_with_instances(cfg.calibration_seeds, lambda: bar.advance(task))
    console.print(f"renders: {len(rendered)} training views, {len(held_out)} held-out views")
    net = BunchNet()
    load_pretrained_encoder(net)
    net.freeze_stem()
    net.train()
    params = [p for p in net.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    average = _weight_average(net, cfg.ema_decay)
    per_epoch = max(1, (len(real) + len(rendered)) // cfg.batch)
    total = per_epoch * cfg.epochs
    warmup = min(50, total // 10)
    cfg.out.mkdir(parents=True, exist_ok=True)
    log_path = cfg.out / "train_log.csv"
    smooth = None
    with log_path.open("w", newline="") as fh, Progress(*progress_cols, console=console) as bar:
        writer = csv.writer(fh)
        writer.writerow(["step", "epoch", "lr", "loss", "bce_foreground", "bce_core", "dice",
                         "focal_centre", "giou", "seconds"])
        task = bar.add_task("training", total=total, info="")
        for step in range(total):
            frac = step / max(total - 1, 1)
            lr = cfg.lr * (min(1.0, (step + 1) / max(warmup, 1))
                           * 0.5 * (1.0 + np.cos(np.pi * frac)))
            for g in opt.param_groups:
                g["lr"] = lr
            x, fg, core, box_t = _batch(real, rendered, rng, cfg)
            out = net(x)
            loss, parts = _loss(out[:, :2], fg, core)
            focal, giou = _box_loss(out[:, 2:], *box_t)
            loss = loss + focal + GIOU_WEIGHT * giou
            parts = (float(loss.detach()), *parts[1:], float(focal.detach()),
                     float(giou.detach()))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if average is not None:
                average.update_parameters(net)
            smooth = parts[0] if smooth is None else 0.95 * smooth + 0.05 * parts[0]
            writer.writerow([step, step // per_epoch, f"{lr:.6g}",
                             *(f"{v:.5f}" for v in parts),
                             f"{time.perf_counter() - start:.1f}"])
            if step % 10 == 0:
                fh.flush()
            bar.update(task, advance=1, info=f"epoch {step // per_epoch + 1}/{cfg.epochs} "
                                             f"loss {smooth:.3f}")
    if average is not None:
        net = average.module
    net.eval()
    torch.save(net.state_dict(), cfg.out / STATE_NAME)
    onnx_path = export_onnx(net, cfg.out / MODEL_NAME, 3 * cfg.input_width // 4,
                            cfg.input_width)
    meta = {"input_width": cfg.input_width, "head": "box",
            "calibration": post.PlattCalibration(features=post.BOX_FEATURES).as_dict()}
    detector = LearnedDetector(onnx_path, threads=cfg.threads, peduncles=False, metadata=meta)
    x, y = calibration_data(detector, calib_photos, held_out)
    calib = post.fit_platt(x, y, names=post.BOX_FEATURES) \
        if len(y) and y.any() and not y.all() \
        else post.PlattCalibration(features=post.BOX_FEATURES)
    meta = {
        "input_width": cfg.input_width,
        "head": "box",
        "calibration": calib.as_dict(),
        "calibration_detections": len(y),
        "calibration_right": int(y.sum()),
        "calibration_confident": int((calib(x) >= 0.9).sum()) if len(y) else 0,
        "calibration_confident_right": int(y[calib(x) >= 0.9].sum()) if len(y) else 0,
        "seed": cfg.seed,
        "epochs": cfg.epochs,
        "steps": total,
        "batch": cfg.batch,
        "crop": cfg.crop,
        "lr": cfg.lr,
        "weight_decay": cfg.weight_decay,
        "ema_decay": cfg.ema_decay,
        "threads": cfg.threads,
        "commit": _commit(),
        "data": str(cfg.data),
        "validation_images": sorted(im.name for im in val_photos),
        "calibration_images": sorted(im.name for im in calib_photos),
        "train_images": len(train_photos),
        "render_seeds": [min(cfg.render_seeds), max(cfg.render_seeds)],
        "calibration_seeds": [min(cfg.calibration_seeds), max(cfg.calibration_seeds)],
        "rendered_views": len(rendered),
        "final_loss": smooth,
        "minutes": (time.perf_counter() - start) / 60.0,
        "torch": torch.__version__,
        **cfg.extra,
    }
    (cfg.out / MODEL_NAME).with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
    console.print(f"wrote {onnx_path}, its metadata and {log_path} in "
                  f"{meta['minutes']:.1f} min (calibration on {len(y)} detections, "
                  f"{int(y.sum())} right)")
    return meta


def _weight_average(net, decay: float):
    """The exponential moving average of ``net``'s weights and buffers (Polyak averaging;
    ``torch.optim.swa_utils``), or None when ``decay`` is 0."""
    if decay == 0.0:
        return None
    from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

    return AveragedModel(net, multi_avg_fn=get_ema_multi_avg_fn(decay), use_buffers=True)


def _render_with_instances(seeds, progress) -> list[tuple[np.ndarray, np.ndarray]]:
    """Held-out rendered views with their (H, W) int32 bunch instance maps (0 = none,
    bunches of ≥ 500 px as the simulated evaluation counts them)."""
    from vendemmia.perception.evaluation import MIN_BUNCH_PIXELS

    out = []
    for frame, seg in D.rendered_views(list(seeds), False, progress):
        truth = np.zeros(seg.category.shape, np.int32)
        bunch = seg.category == 1
        for k, i in enumerate(np.unique(seg.instance[bunch])):
            m = bunch & (seg.instance == i)
            if m.sum() >= MIN_BUNCH_PIXELS:
                truth[m] = k + 1
        out.append((frame.rgb, truth))
    return out

"""The learned backend: bunch instances from the network (ONNX Runtime), peduncles found
geometrically as by the classical backend.

``LearnedDetector().detect(frame)``:

1. the frame's RGB is resized to the network's input (``input_width`` wide, the height in
   proportion rounded to a multiple of 32) and normalised;
2. the ONNX model (shipped in ``vendemmia/perception/weights/``, run by ONNX Runtime on the
   CPU; nothing is downloaded) gives foreground and core logits, and (the box head) a
   centre heatmap and four side distances, at a quarter of that size;
3. the box head's peaks give the bunches' boxes
   (:func:`~vendemmia.perception.learned.box_head.decode`), and
   :mod:`~vendemmia.perception.learned.postprocess` gives each a mask (the foreground in its
   box) and a calibrated score; boxes and masks are scaled to the frame's size (a model
   without a box head: instances from the core seeds, as the post-processing describes);
4. when the frame has depth readings, each bunch's peduncle candidates are searched above it
   with the classical backend's geometric search
   (:meth:`~vendemmia.perception.colour_detector.ColourDetector.peduncle_candidates`: colour
   classes, depth consistency, line fit, cane junction) and scored by its calibration, so
   that the cut-point pipeline works unchanged. Without depth (a photo) no peduncle is
   reported.

Only the frame is read. The model file's metadata (a JSON beside it) holds the input width,
the calibration and where the weights came from.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.special import expit

from vendemmia.camera import RgbdFrame
from vendemmia.errors import ConfigurationError, InputError
from vendemmia.perception import localisation as loc
from vendemmia.perception.detector import check_frame
from vendemmia.perception.learned import box_head as bh
from vendemmia.perception.learned import postprocess as post
from vendemmia.perception.types import BUNCH, PEDUNCLE, Detection, mask_bbox

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
MODEL_NAME = "bunch_net.onnx"
MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)

Forward = Callable[[NDArray[np.float32]], NDArray[np.float32]]
"""(1, 3, h, w) normalised image → (1, C, h/4, w/4) maps (C = 2: mask head only, 7: with
the box head; see :mod:`~vendemmia.perception.learned.network`)."""


def default_model_path() -> Path:
    """The shipped model file."""
    return WEIGHTS_DIR / MODEL_NAME


def load_metadata(model_path: str | Path) -> dict:
    """The JSON beside a model file (``bunch_net.json`` beside ``bunch_net.onnx``)."""
    meta = Path(model_path).with_suffix(".json")
    if not meta.is_file():
        raise ConfigurationError(f"{meta} not found beside the model {model_path}")
    return json.loads(meta.read_text())


def onnx_forward(model_path: str | Path, threads: int | None = None) -> Forward:
    """An ONNX Runtime session on the CPU as a :data:`Forward` callable (``threads``: intra-op
    threads, default ONNX Runtime's choice)."""
    import onnxruntime as ort

    path = Path(model_path)
    if not path.is_file():
        raise ConfigurationError(f"model file {path} not found")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)
                                or threads < 1):
        raise InputError("threads", f"must be a whole number >= 1, got {threads!r}")
    options = ort.SessionOptions()
    if threads is not None:
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
    options.log_severity_level = 3
    session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    name = session.get_inputs()[0].name

    def forward(image: NDArray[np.float32]) -> NDArray[np.float32]:
        return session.run(None, {name: image})[0]

    return forward


def input_size(height: int, width: int, input_width: int) -> tuple[int, int]:
    """(h, w) of the network input for a (height, width) frame: ``input_width`` wide (a
    multiple of 32), the height in proportion rounded to a multiple of 32."""
    w = max(32, 32 * round(input_width / 32))
    h = max(32, 32 * round(height * w / width / 32))
    return h, w


def preprocess(rgb: NDArray[np.uint8], size: tuple[int, int]) -> NDArray[np.float32]:
    """(H, W, 3) uint8 RGB → (1, 3, h, w) float32 normalised network input."""
    h, w = size
    small = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
    # (v / 255 − mean) / std per channel, planar: one multiply-add per channel plane.
    x = np.empty((1, 3, h, w), dtype=np.float32)
    for c in range(3):
        np.multiply(small[:, :, c], np.float32(1.0 / (255.0 * STD[c])), out=x[0, c])
        x[0, c] -= np.float32(MEAN[c] / STD[c])
    return x


class LearnedDetector:
    """The learned bunch detector (see module docstring).

    Args:
        model_path: the ONNX file (default the shipped one); its JSON metadata beside it.
        threads: ONNX Runtime intra-op threads (default its own choice).
        peduncles: search peduncles geometrically (needs depth readings).
        forward: instead of the ONNX session, any :data:`Forward` (e.g. the PyTorch model,
            to compare the two); the metadata still comes from ``model_path`` unless
            ``metadata`` is given.
        metadata: the metadata dict (input width, calibration) instead of the JSON file.
    """

    def __init__(self, model_path: str | Path | None = None, threads: int | None = None,
                 peduncles: bool = True, forward: Forward | None = None,
                 metadata: dict | None = None) -> None:
        path = Path(model_path) if model_path is not None else default_model_path()
        self.model_path = path
        self.metadata = metadata if metadata is not None else load_metadata(path)
        try:
            self.input_width = int(self.metadata.get("input_width", 384))
            self.calibration = post.PlattCalibration.from_dict(self.metadata["calibration"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigurationError(f"bad model metadata for {path}: {exc}") from exc
        self.forward = forward if forward is not None else onnx_forward(path, threads)
        self.peduncles = bool(peduncles)
        self._colour = None
        self.last_timing: dict[str, float] = {}

    def _classical(self):
        if self._colour is None:
            from vendemmia.perception.colour_detector import ColourDetector

            self._colour = ColourDetector()
        return self._colour

    def _maps(self, rgb: NDArray[np.uint8]) -> tuple[NDArray[np.float32], tuple[int, int]]:
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8 or min(rgb.shape[:2]) < 8:
            raise InputError("rgb", f"expected (H, W, 3) uint8 with H, W >= 8, got "
                             f"{rgb.dtype} {rgb.shape}")
        size = input_size(rgb.shape[0], rgb.shape[1], self.input_width)
        logits = np.asarray(self.forward(preprocess(rgb, size)))
        if logits.ndim != 4 or logits.shape[0] != 1 or logits.shape[1] not in (2, 7):
            raise ConfigurationError(f"the model returned shape {logits.shape}, expected "
                                     "(1, 2 or 7, h, w)")
        return logits[0], size

    def probabilities(self, rgb: NDArray[np.uint8]) -> tuple[NDArray[np.float32],
                                                              NDArray[np.float32]]:
        """Foreground and core probabilities, each (h, w) at the network input's size, of an
        (H, W, 3) uint8 image."""
        logits, size = self._maps(rgb)
        return post.probabilities(logits[:2], size)

    def bunches(self, rgb: NDArray[np.uint8]) -> list[Detection]:
        """Bunch detections (masks of the image's size, calibrated scores) of an RGB image."""
        t0 = time.perf_counter()
        logits, size = self._maps(rgb)
        if logits.shape[0] == 7:
            return self._box_bunches(rgb, logits, size, t0)
        p_fg, p_core = post.probabilities(logits[:2], size)
        t1 = time.perf_counter()
        labels, n = post.instances(p_fg, p_core)
        feats = post.instance_features(labels, n, p_fg, p_core)
        scores = self.calibration(feats) if n else np.zeros(0)
        out = []
        for k, mask in enumerate(post.full_masks(labels, n, rgb.shape[:2])):
            if not mask.any():
                continue
            out.append(Detection(BUNCH, mask, float(scores[k]), mask_bbox(mask), -1,
                                 tuple(float(f) for f in feats[k])))
        self.last_timing = {"network_s": t1 - t0, "instances_s": time.perf_counter() - t1}
        return out

    def _box_bunches(self, rgb: NDArray[np.uint8], maps: NDArray[np.float32],
                     size: tuple[int, int], t0: float) -> list[Detection]:
        """Bunches from the box head: boxes, their masks (the foreground in the box) and
        calibrated scores; boxes and masks at the image's size."""
        t1 = time.perf_counter()
        heat = expit(maps[2].astype(np.float32))
        boxes, peaks, _ = bh.decode(heat, bh.side_distances(maps[3:7]))
        (p_fg,) = post.probabilities(maps[:1], size)  # the core map is not used here
        labels, feats = post.box_instances(boxes, peaks, p_fg)
        scores = self.calibration(feats) if len(boxes) else np.zeros(0)
        height, width = rgb.shape[:2]
        sx, sy = width / size[1], height / size[0]
        up, regions = post.upsampled_labels(labels, len(boxes), (height, width))
        out = []
        for k, region in enumerate(regions):
            x0, y0, x1, y1 = boxes[k]
            u0, v0 = max(int(np.floor(x0 * sx)), 0), max(int(np.floor(y0 * sy)), 0)
            u1 = min(int(np.ceil(x1 * sx)) - 1, width - 1)
            v1 = min(int(np.ceil(y1 * sy)) - 1, height - 1)
            if u1 < u0 or v1 < v0 or region is None:
                continue
            # The mask kept inside its box (resizing the labels may spill a pixel over).
            rows = slice(max(region[0].start, v0), min(region[0].stop, v1 + 1))
            cols = slice(max(region[1].start, u0), min(region[1].stop, u1 + 1))
            if rows.stop <= rows.start or cols.stop <= cols.start:
                continue
            inside = up[rows, cols] == k + 1
            if not inside.any():
                continue
            mask = np.zeros((height, width), dtype=bool)
            mask[rows, cols] = inside
            out.append(Detection(BUNCH, mask, float(scores[k]), (u0, v0, u1, v1), -1,
                                 tuple(float(f) for f in feats[k])))
        self.last_timing = {"network_s": t1 - t0, "instances_s": time.perf_counter() - t1}
        return out

    def detect(self, frame: RgbdFrame) -> list[Detection]:
        """Bunch and peduncle detections of ``frame`` (every candidate, with its score)."""
        frame = check_frame(frame)
        bunches = self.bunches(frame.rgb)
        if not self.peduncles or not bunches or not (frame.depth > 0).any():
            return bunches
        from vendemmia.perception.score import peduncle_gate

        colour = self._classical()
        prob, depth = colour.bunch_probability(frame)
        union = np.zeros(prob.shape[:2], dtype=bool)
        for b in bunches:
            union |= b.mask[::2, ::2][: union.shape[0], : union.shape[1]]
        out: list[Detection] = []
        for b in bunches:
            parent = len(out)
            out.append(b)
            geo = loc.bunch_geometry(frame, b.mask, 0.0, bbox=b.bbox)
            if geo is None:
                continue
            for cand in colour.peduncle_candidates(frame, geo, prob, depth, union):
                ps = (float(colour.peduncle_score(cand.features))
                      if peduncle_gate(cand.features) else 0.0)
                pv, pu = cand.line.pixels[:, 0], cand.line.pixels[:, 1]
                pb = (int(pu.min()), int(pv.min()), int(pu.max()), int(pv.max()))
                out.append(Detection(PEDUNCLE, cand.mask, ps, pb, parent, cand.features))
        return out

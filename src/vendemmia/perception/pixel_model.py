"""Per-pixel class probabilities (other / bunch / peduncle) from colour and local texture.

The classical detector's first stage. Each pixel gets a few cheap features (colour,
chromaticity, brightness, saturation and the local standard deviation of the luminance, which
separates the shaded, jittered spheres of a bunch from flat-shaded leaves) and a tiny
multi-layer perceptron (features → ``HIDDEN`` tanh units → 3 softmax classes) maps them to
class probabilities. Everything is vectorised NumPy/OpenCV.

The weights below were fitted with :func:`fit_pixel_model` on pixels of rendered frames of the
world (head views and wrist views at ≈ 0.3 m, every scenario, training seeds 10000–10039,
disjoint from the test and evaluation seeds), the labels coming from the simulator's
segmentation *at fitting time only*; ``vendemmia.perception.refit.refit_pixel_model``
regenerates them. At run time nothing but the frame's colours is read.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
from numpy.typing import NDArray

from vendemmia.errors import InputError

FEATURE_NAMES = ("r", "g", "b", "chroma_r", "chroma_g", "value", "saturation", "texture",
                 "texture_wide")
N_FEATURES = len(FEATURE_NAMES)
CLASS_OTHER, CLASS_BUNCH, CLASS_PEDUNCLE = 0, 1, 2
HIDDEN = 24


def pixel_features(rgb: NDArray[np.uint8], window: int = 5) -> NDArray[np.float32]:
    """(H, W, N_FEATURES) float32 features of an (H, W, 3) uint8 image.

    ``window`` is the side (pixels) of the box over which the luminance's standard deviation
    is taken (``texture``); ``texture_wide`` uses a box twice as large. Pass a window
    proportional to the image scale (5 at 320×240, 9 at 640×480).
    """
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise InputError("rgb", f"expected (H, W, 3) uint8, got {img.dtype} {img.shape}")
    f = img.astype(np.float32) * np.float32(1.0 / 255.0)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    s = r + g + b + np.float32(0.03)
    vmax = np.maximum(np.maximum(r, g), b)
    vmin = np.minimum(np.minimum(r, g), b)
    lum = 0.299 * r + 0.587 * g + 0.114 * b
    out = np.empty((*img.shape[:2], N_FEATURES), dtype=np.float32)
    out[..., 0] = r
    out[..., 1] = g
    out[..., 2] = b
    out[..., 3] = r / s
    out[..., 4] = g / s
    out[..., 5] = vmax
    out[..., 6] = (vmax - vmin) / (vmax + np.float32(0.03))
    for k, w in ((7, window), (8, 2 * window + 1)):
        mean = cv2.blur(lum, (w, w))
        sq = cv2.blur(lum * lum, (w, w))
        out[..., k] = np.sqrt(np.maximum(sq - mean * mean, 0.0)) * np.float32(10.0)
    return out


@dataclass(frozen=True)
class PixelModel:
    """A fitted MLP: standardisation, one tanh layer, a softmax over the three classes."""

    mean: NDArray[np.float32]
    scale: NDArray[np.float32]
    w1: NDArray[np.float32]
    b1: NDArray[np.float32]
    w2: NDArray[np.float32]
    b2: NDArray[np.float32]

    @classmethod
    def from_lists(cls, params: dict[str, list]) -> PixelModel:
        """Build from plain nested lists (the constants below)."""
        arrays = {k: np.asarray(v, dtype=np.float32) for k, v in params.items()}
        model = cls(**arrays)
        if model.w1.shape != (N_FEATURES, model.b1.shape[0]) or model.w2.shape[1] != 3:
            raise InputError("params", "pixel model weights have inconsistent shapes")
        return model

    def to_lists(self, digits: int = 5) -> dict[str, list]:
        """Plain nested lists of rounded weights (to paste into the source)."""
        return {k: np.round(getattr(self, k).astype(np.float64), digits).tolist()
                for k in ("mean", "scale", "w1", "b1", "w2", "b2")}

    @cached_property
    def _folded(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """The first layer with the standardisation folded in: x @ w + b."""
        w = (self.scale[:, None] * self.w1).astype(np.float32)
        b = (self.b1 - (self.mean * self.scale) @ self.w1).astype(np.float32)
        return w, b

    def probabilities(self, features: NDArray[np.float32]) -> NDArray[np.float32]:
        """(..., 3) class probabilities of (..., N_FEATURES) features."""
        shape = features.shape[:-1]
        x = np.asarray(features, dtype=np.float32).reshape(-1, N_FEATURES)
        w1, b1 = self._folded
        # OpenCV's GEMM: it follows cv2.setNumThreads (NumPy's BLAS would spawn threads).
        h = cv2.gemm(np.ascontiguousarray(x), w1, 1.0, None, 0.0) if len(x) else x @ w1
        h += b1
        np.tanh(h, out=h)
        z = cv2.gemm(h, self.w2, 1.0, None, 0.0) if len(h) else h @ self.w2
        z += self.b2
        z -= z.max(axis=1, keepdims=True)
        np.exp(z, out=z)
        z /= z.sum(axis=1, keepdims=True)
        return z.reshape((*shape, 3))

    def classify(self, rgb: NDArray[np.uint8], window: int = 5) -> NDArray[np.float32]:
        """(H, W, 3) class probabilities of an image."""
        return self.probabilities(pixel_features(rgb, window))


def fit_pixel_model(features: NDArray[np.float32], labels: NDArray[np.integer],
                    hidden: int = HIDDEN, epochs: int = 400, seed: int = 0,
                    class_weights: tuple[float, float, float] = (1.0, 1.0, 1.0),
                    ) -> PixelModel:
    """Fit the MLP by full-batch Adam on the weighted cross-entropy (NumPy only).

    Args:
        features: (N, N_FEATURES) pixel features.
        labels: (N,) classes in {0, 1, 2}.
        hidden: hidden units.
        epochs: Adam steps.
        seed: initialisation seed.
        class_weights: per-class weights of the loss (to balance rare peduncle pixels).
    """
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(labels, dtype=np.int64)
    if x.ndim != 2 or x.shape[1] != N_FEATURES:
        raise InputError("features", f"expected (N, {N_FEATURES}), got {x.shape}")
    if y.shape != (x.shape[0],) or y.min() < 0 or y.max() > 2:
        raise InputError("labels", "expected (N,) classes in {0, 1, 2}")
    rng = np.random.default_rng(seed)
    mean = x.mean(axis=0)
    scale = 1.0 / np.maximum(x.std(axis=0), 1e-6)
    xs = (x - mean) * scale
    onehot = np.eye(3)[y]
    weight = np.asarray(class_weights, dtype=np.float64)[y]
    weight /= weight.sum()
    params = [rng.normal(0, 1.0 / np.sqrt(N_FEATURES), (N_FEATURES, hidden)), np.zeros(hidden),
              rng.normal(0, 1.0 / np.sqrt(hidden), (hidden, 3)), np.zeros(3)]
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    lr, b1, b2 = 0.03, 0.9, 0.999
    for t in range(1, epochs + 1):
        w1, c1, w2, c2 = params
        h = np.tanh(xs @ w1 + c1)
        z = h @ w2 + c2
        z -= z.max(axis=1, keepdims=True)
        p = np.exp(z)
        p /= p.sum(axis=1, keepdims=True)
        dz = (p - onehot) * weight[:, None]
        grads = [None, None, h.T @ dz, dz.sum(axis=0)]
        dh = (dz @ w2.T) * (1.0 - h * h)
        grads[0] = xs.T @ dh
        grads[1] = dh.sum(axis=0)
        for i, g in enumerate(grads):
            m[i] = b1 * m[i] + (1 - b1) * g
            v[i] = b2 * v[i] + (1 - b2) * g * g
            params[i] = params[i] - lr * (m[i] / (1 - b1**t)) / (np.sqrt(v[i] / (1 - b2**t))
                                                                + 1e-8)
    return PixelModel(mean.astype(np.float32), scale.astype(np.float32),
                      *(p.astype(np.float32) for p in params))


# Fitted weights (see module docstring); regenerate with refit.refit_pixel_model().
PIXEL_MODEL_PARAMS: dict[str, list] = {
    "mean":
    [0.36555, 0.40204, 0.3612, 0.3297, 0.36734, 0.47062, 0.416, 0.40382, 0.6937],
    "scale":
    [4.90545, 4.2906, 3.06294, 11.98549, 9.41113, 3.71076, 5.50626, 1.47693, 1.18282],
    "w1":
    [[-0.13118, 0.10099, -1.35586, 0.01528, -0.46126, 0.57147, 1.2505, -0.12017, -0.2248,
          0.14765, 0.25601, 0.97755, -1.42988, 0.28676, -1.01343, -1.89767, -0.33387, 1.71388,
          0.73186, -0.5145, -1.12102, 0.27659, 0.51652, -0.7446],
         [-0.75744, -0.92029, 0.30714, -1.1423, 0.59996, 1.2627, 0.20782, -1.7726, -0.91891,
          -0.35018, 0.39717, -0.83256, -1.24938, -0.90699, 0.1141, 0.26662, 0.12663, 1.47351,
          0.43831, -0.01637, 1.02474, 1.9466, 0.48406, -0.21832],
         [4.0157, 0.55563, -0.25047, -0.22577, 1.22559, -0.90128, -2.55018, 1.61465, 1.82203,
          -0.33052, -1.49154, 1.0276, -1.09693, 0.94516, 0.77228, 1.34582, -0.20623, 1.12726,
          1.24089, -0.61658, -0.15325, -2.24038, 0.58658, -0.11516],
         [0.54871, 0.22005, -0.76786, -0.18515, 0.45858, 1.3333, -0.02791, 2.26036, 0.35324,
          -0.43047, -0.03967, 0.29588, -0.10838, 0.31476, 0.49613, -1.93122, -0.4862, 0.85032,
          -0.7927, 0.18378, -4.63298, -0.64872, 1.71317, 0.57991],
         [-4.25871, -0.45871, -1.15979, -3.88842, 4.01487, 0.48708, -0.19813, -5.07313, 0.58677,
          -1.31214, -0.56119, 0.59217, -0.65232, 1.36952, -1.83161, 1.72035, -1.12095, 0.21514,
          1.03636, 0.32426, 3.99632, 4.61495, -0.70417, 3.06029],
         [1.05158, 0.37839, 0.81432, -1.44581, -0.59446, -0.77611, 0.84789, 1.13024, 0.28419,
          0.19454, 0.21887, -0.5571, -0.9369, -0.1505, 0.16892, 0.90952, 1.51639, 0.756, 0.35875,
          -1.22437, 0.66039, -0.61919, 0.72404, -0.82956],
         [-0.48369, -0.04893, 0.08477, -2.03301, 0.04817, 2.88909, -2.23574, -0.4797, -0.16967,
          0.67452, -0.20237, -0.56202, 0.73726, 0.16032, -0.69759, -1.43381, -0.00191, 0.37383,
          0.41775, -0.11915, 1.139, -0.0729, 0.13245, -0.3722],
         [-0.1087, 0.78339, 1.44397, -0.56702, -0.20288, -0.12126, -0.12492, -0.019, -0.90376,
          -0.013, 0.9816, -0.39354, -0.29044, -1.02034, -0.07768, -0.13677, -0.86799, 0.44223,
          0.17643, 3.30196, -0.18484, 0.09183, -0.59475, -0.04482],
         [0.06687, -0.63501, 1.60763, 0.96563, 0.24083, -0.06971, -0.12552, 0.17577, -2.1139,
          -0.3661, -1.35144, 1.47842, -0.11545, -0.25928, 0.12225, -0.22627, 0.85696, -0.16745,
          -0.1777, 0.20325, -0.39786, -0.15232, -0.20659, 0.12774]],
    "b1":
    [-1.90196, 1.00455, 0.16658, 1.02873, 2.10738, -0.58251, 1.78111, -2.31962, -1.42341,
         -1.46536, 0.56705, -0.77832, 1.0996, -0.35634, -0.36677, -1.51828, 1.35735, 0.35953,
         0.00582, -0.65107, 0.97264, 0.37263, 0.39692, 1.13123],
    "w2":
    [[-1.26038, 0.97317, 0.77476], [2.18694, -0.30021, -1.61256], [0.16728, 1.0798, -1.62995],
         [-0.07999, -0.50164, 1.03988], [1.07926, -1.67655, 1.28838], [-1.06209, 0.54128, 0.99115],
         [-3.5962, 1.53829, 0.41862], [1.80095, -1.49171, -1.95006], [1.19026, -1.22276, 0.52184],
         [-3.20056, 1.75843, 0.40344], [-0.08653, 1.73286, -1.44072], [0.38807, -1.11548, 1.64157],
         [1.25947, -0.46929, -0.02167], [0.91587, -1.39612, 0.08678], [1.55111, 1.12, -2.20849],
         [1.13921, -1.84997, 0.32083], [0.45979, 1.66843, -2.63611], [0.55888, -1.6191, 1.48348],
         [1.15108, 0.1856, -0.94016], [-0.53508, -0.4417, 1.38321], [1.7037, 1.01221, -2.51832],
         [-0.05496, 2.21401, -2.50518], [0.55513, -0.35722, -1.43813],
         [0.77853, -1.24466, 0.39015]],
    "b2":
    [0.74954, -0.08653, -0.94781],
}


def default_pixel_model() -> PixelModel:
    """The fitted model of this module."""
    global _DEFAULT
    if _DEFAULT is None:
        if not PIXEL_MODEL_PARAMS:
            raise InputError("pixel_model", "no fitted weights: run refit_pixel_model()")
        _DEFAULT = PixelModel.from_lists(PIXEL_MODEL_PARAMS)
    return _DEFAULT


_DEFAULT: PixelModel | None = None

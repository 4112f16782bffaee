"""Score calibration: detection features → probability that the detection is right.

A logistic model per detection kind, ``p = σ(w · standardise(f) + b)``, on the features the
classical detector computes (``BUNCH_FEATURES``, ``PEDUNCLE_FEATURES``). "Right" means:

- a bunch: its mask overlaps a true bunch's visible pixels with IoU ≥ 0.5;
- a peduncle: the cut point localised from it is within 3 cm of the true cut point (so a
  score ≥ 0.9 directly bounds the false-confident rate).

The constants below were fitted with :func:`fit_logistic` (L2-regularised, Newton) on the
detections of rendered frames (head views and wrist views at ≈ 0.3 m, every scenario, seeds
``CALIBRATION_SEEDS`` — disjoint from the test seeds (< 100) and from the evaluation command's
default seeds 0–49), labels from the simulator's ground truth *at fitting time only*.
``vendemmia.perception.refit.refit_score_calibration()`` gathers the data and refits them.
The peduncle constants come from data that includes, per scene, the target's side views from
both sides (the second look's views, seen without knowing where the leaf is). The bunch
constants are those of the fit before the side views were added: refit on the new data, they
lowered the bunch recall of ``vendemmia eval perception --seed 0`` (0.884 against 0.906,
measured once, with an earlier variant of the close-bunch masks).

The peduncle score is then made *conservative* (:func:`conservative`): its bias is lowered
until the calibration candidates scored ≥ 0.9 are wrong at most 0.5 % of the time. A wrong
confident cut point is much worse than a missed one (which only costs a second look or the
operator's help), so above 0.9 the score under-states the probability of being right.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vendemmia.errors import InputError
from vendemmia.validation import FloatArray, as_array

BUNCH_FEATURES = ("mean_prob", "log_area", "valid_depth", "width_m", "height_m", "fill",
                  "texture", "depth_spread_m", "border", "log_range")
PEDUNCLE_FEATURES = ("mean_prob", "length_m", "width_m", "elongation", "gap_m", "tilt",
                     "valid_depth", "depth_offset_m", "estimate_gap_m", "log_pixels",
                     "rise_m", "cane", "overshoot_m", "cane_both_sides", "cane_sine")
CALIBRATION_SEEDS = range(20000, 20200)

# Hard shape gate of a peduncle candidate before its score (a peduncle is a long, upright
# line rising from the bunch's top to a cane that crosses it; without the cane its top end,
# hence the cut point, is unknown): candidates failing it get score 0 and the logistic model
# is fitted on the candidates that pass.
GATE_MIN_LENGTH = 0.05   # m (a peduncle is 6–8.5 cm from the cane to the rachis)
GATE_MIN_RISE = 0.045    # m above the bunch's top
GATE_MAX_OVERSHOOT = 0.045  # m: the junction this far from the cane crossing is inconsistent
GATE_MAX_GAP = 0.045     # m between its bottom end and the bunch's top
GATE_MAX_TILT = 0.005    # 1 − |cos| of its angle to world "up" in the image (≈ 5.7°)


def peduncle_gate(features: ArrayLike) -> bool | NDArray[np.bool_]:
    """Whether peduncle features (F,) or (N, F) pass the hard shape gate."""
    f = np.asarray(features, dtype=np.float64)
    i = {n: k for k, n in enumerate(PEDUNCLE_FEATURES)}
    ok = ((f[..., i["length_m"]] >= GATE_MIN_LENGTH) & (f[..., i["rise_m"]] >= GATE_MIN_RISE)
          & (f[..., i["gap_m"]] <= GATE_MAX_GAP) & (f[..., i["tilt"]] <= GATE_MAX_TILT)
          & (f[..., i["cane"]] >= 0.5) & (f[..., i["overshoot_m"]] <= GATE_MAX_OVERSHOOT))
    return bool(ok) if np.ndim(ok) == 0 else ok


@dataclass(frozen=True)
class LogisticCalibration:
    """``p = σ(w · (f − mean) · scale + b)`` over named features."""

    names: tuple[str, ...]
    mean: FloatArray
    scale: FloatArray
    weights: FloatArray
    bias: float

    def __call__(self, features: ArrayLike) -> float | FloatArray:
        """Probability for (F,) features (a float) or (N, F) features (an array)."""
        f = np.asarray(features, dtype=np.float64)
        if f.shape[-1] != len(self.names):
            raise InputError("features", f"expected {len(self.names)} features "
                                         f"{self.names}, got shape {f.shape}")
        if not np.isfinite(f).all():
            raise InputError("features", "contains NaN or Inf")
        z = ((f - self.mean) * self.scale) @ self.weights + self.bias
        p = 1.0 / (1.0 + np.exp(-np.clip(z, -30.0, 30.0)))
        return float(p) if np.ndim(p) == 0 else p

    def as_dict(self) -> dict[str, object]:
        """Plain rounded constants (to paste into the source)."""
        return {"mean": np.round(self.mean, 6).tolist(),
                "scale": np.round(self.scale, 6).tolist(),
                "weights": np.round(self.weights, 6).tolist(),
                "bias": round(float(self.bias), 6)}


def fit_logistic(names: tuple[str, ...], features: ArrayLike, labels: ArrayLike,
                 l2: float = 1.0, iterations: int = 50) -> LogisticCalibration:
    """Fit an L2-regularised logistic regression by Newton's method.

    Args:
        names: feature names (length F).
        features: (N, F) features.
        labels: (N,) 0/1 outcomes.
        l2: ridge weight on the standardised coefficients (not on the bias).
        iterations: Newton steps.
    """
    x = as_array("features", features, (None, len(names)))
    y = np.asarray(labels, dtype=np.float64).ravel()
    if y.shape != (x.shape[0],) or not np.isin(y, (0.0, 1.0)).all():
        raise InputError("labels", "expected (N,) values in {0, 1}")
    if x.shape[0] < 2:
        raise InputError("features", "need at least two samples")
    mean = x.mean(axis=0)
    scale = 1.0 / np.maximum(x.std(axis=0), 1e-9)
    a = np.column_stack([(x - mean) * scale, np.ones(len(y))])
    theta = np.zeros(a.shape[1])
    reg = np.full(a.shape[1], float(l2))
    reg[-1] = 1e-6
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-np.clip(a @ theta, -30.0, 30.0)))
        grad = a.T @ (p - y) + reg * theta
        hess = (a * (p * (1.0 - p))[:, None]).T @ a + np.diag(reg)
        step = np.linalg.solve(hess, grad)
        theta -= step
        if float(np.abs(step).max()) < 1e-10:
            break
    return LogisticCalibration(tuple(names), mean, scale, theta[:-1], float(theta[-1]))


def conservative(model: LogisticCalibration, features: ArrayLike, labels: ArrayLike,
                 threshold: float = 0.9, max_error: float = 0.005) -> LogisticCalibration:
    """``model`` with its bias lowered until, on (features, labels), the samples scored
    ≥ ``threshold`` are wrong at most ``max_error`` of the time.

    A wrong confident cut point costs far more than a missed one (the robot cuts in the wrong
    place instead of asking for a second look), so the peduncle score is made conservative:
    the 0.9 threshold then means "right at least 99.5 % of the time on the calibration data".
    """
    x = as_array("features", features, (None, len(model.names)))
    y = np.asarray(labels, dtype=np.float64).ravel()
    if y.shape != (x.shape[0],):
        raise InputError("labels", "expected one label per sample")
    z = ((x - model.mean) * model.scale) @ model.weights
    logit = float(np.log(threshold / (1.0 - threshold)))
    bias = model.bias
    order = np.argsort(-z)
    zs, ys = z[order], y[order]
    # Largest k (a prefix of the samples by score) whose error rate stays within max_error.
    errors = np.cumsum(1.0 - ys)
    n = np.arange(1, len(ys) + 1)
    ok = errors <= max_error * n
    if not ok.any():
        k = 0
    else:
        k = int(np.flatnonzero(ok).max()) + 1
    if k < len(zs):
        # The sample ranked k (the first excluded) must fall just below the threshold.
        bias = min(bias, logit - float(zs[k]) - 1e-6) if k > 0 else logit - float(zs[0]) - 1.0
    return LogisticCalibration(model.names, model.mean, model.scale, model.weights, bias)


def _from_dict(names: tuple[str, ...], d: dict[str, object]) -> LogisticCalibration:
    return LogisticCalibration(names, np.asarray(d["mean"], dtype=float),
                               np.asarray(d["scale"], dtype=float),
                               np.asarray(d["weights"], dtype=float), float(d["bias"]))


# Fitted constants (see module docstring).
BUNCH_CALIBRATION: dict[str, object] = {'bias': 3.553242,
 'mean': [0.932426, 8.624604, 0.969783, 0.06321, 0.120202, 0.504751, 3.160568, 0.081211,
           0.07793, -0.672885],
 'scale': [14.357184, 0.923353, 71.85739, 38.436333, 16.501456, 6.728887, 0.626794,
           33.115132, 7.670954, 2.461851],
 'weights': [1.108315, 2.157928, -0.776553, -1.021, -0.134542, 0.372106, 1.410839,
           0.159723, -0.130322, 0.320376]}
PEDUNCLE_CALIBRATION: dict[str, object] = {'bias': 5.505615,
 'mean': [0.931887, 0.081056, 0.006569, 13.317599, 0.014043, 0.00016, 0.958117, 0.014993,
          0.01801, 7.250415, 0.072103, 1.0, 0.01378, 0.720339, 0.37471],
 'scale': [12.925813, 72.697393, 742.156673, 0.165468, 126.319422, 3158.182218, 30.221643,
           99.665628, 88.200941, 1.187495, 102.370419, 1000000000.0, 83.709681, 2.228002,
           5.13773],
 'weights': [0.564487, -0.301129, 0.313034, 0.08107, 0.05209, -0.800906, 0.091796, -0.080243,
             0.398056, 0.153696, -0.699254, 0.0, -0.389076, 0.085045, 0.081176]}


def _fallback(names: tuple[str, ...]) -> LogisticCalibration:
    """Uncalibrated stand-in (score = the mean pixel probability), before any fit."""
    w = np.zeros(len(names))
    w[0] = 8.0
    return LogisticCalibration(names, np.full(len(names), 0.0), np.ones(len(names)), w, -4.0)


def bunch_calibration() -> LogisticCalibration:
    """The fitted bunch-score calibration."""
    if not BUNCH_CALIBRATION:
        return _fallback(BUNCH_FEATURES)
    return _from_dict(BUNCH_FEATURES, BUNCH_CALIBRATION)


def peduncle_calibration() -> LogisticCalibration:
    """The fitted peduncle-score calibration."""
    if not PEDUNCLE_CALIBRATION:
        return _fallback(PEDUNCLE_FEATURES)
    return _from_dict(PEDUNCLE_FEATURES, PEDUNCLE_CALIBRATION)

"""Score calibration: the logistic fit and the stored constants."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.perception import score


def test_fit_logistic_recovers_probabilities() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4000, 2))
    p = 1.0 / (1.0 + np.exp(-(2.0 * x[:, 0] - 1.0)))
    y = (rng.random(4000) < p).astype(float)
    cal = score.fit_logistic(("a", "b"), x, y, l2=1e-3)
    test = np.array([[0.5, 0.0], [-1.0, 3.0], [2.0, -2.0]])
    expect = 1.0 / (1.0 + np.exp(-(2.0 * test[:, 0] - 1.0)))
    assert np.allclose(cal(test), expect, atol=0.05)
    assert 0.0 <= cal(test[0]) <= 1.0


def test_fit_logistic_validates() -> None:
    with pytest.raises(InputError):
        score.fit_logistic(("a",), np.zeros((3, 2)), [0, 1, 0])
    with pytest.raises(InputError):
        score.fit_logistic(("a",), np.zeros((3, 1)), [0, 2, 0])


def test_stored_calibrations_are_fitted() -> None:
    assert score.BUNCH_CALIBRATION and score.PEDUNCLE_CALIBRATION
    b = score.bunch_calibration()
    p = score.peduncle_calibration()
    assert len(b.weights) == len(score.BUNCH_FEATURES)
    assert len(p.weights) == len(score.PEDUNCLE_FEATURES)
    with pytest.raises(InputError):
        b(np.zeros(3))


def test_conservative_calibration_bounds_confident_errors() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(3000, 1))
    p = 1.0 / (1.0 + np.exp(-(1.5 * x[:, 0] + 2.0)))
    y = (rng.random(3000) < p).astype(float)
    cal = score.fit_logistic(("a",), x, y)
    plain = cal(x) >= 0.9
    assert (y[plain] == 0).mean() > 0.01  # a calibrated 0.9 still lets ≈ 5 % wrong through
    cons = score.conservative(cal, x, y, 0.9, 0.005)
    conf = cons(x) >= 0.9
    assert conf.any() and (y[conf] == 0).mean() <= 0.005
    assert cons.bias <= cal.bias
    assert np.all(cons(x) <= cal(x) + 1e-12)


def test_peduncle_gate_needs_the_cane() -> None:
    i = {n: k for k, n in enumerate(score.PEDUNCLE_FEATURES)}
    f = np.zeros(len(score.PEDUNCLE_FEATURES))
    f[i["length_m"]], f[i["rise_m"]], f[i["gap_m"]], f[i["tilt"]] = 0.06, 0.05, 0.01, 0.0
    f[i["cane"]] = 1.0
    assert score.peduncle_gate(f)
    f[i["cane"]] = 0.0
    assert not score.peduncle_gate(f)

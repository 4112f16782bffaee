"""The evaluation command's figures on a couple of scenes."""

from __future__ import annotations

import pytest

from vendemmia.errors import InputError
from vendemmia.perception.evaluation import evaluate_perception, format_evaluation

KEYS = ("bunch_f1", "peduncle_precision", "peduncle_recall", "cut_point_rmse_m",
        "cut_point_median_m", "false_confident_rate", "frame_ms_median", "scenes")


def test_evaluate_two_scenes() -> None:
    figures = evaluate_perception(scenes=2, seed=0)
    for key in KEYS:
        assert key in figures
    assert figures["scenes"] == 2
    assert figures["frames"] >= 3
    assert figures["bunch_f1"] > 0.8
    text = format_evaluation(figures)
    assert "F1" in text and "false-confident" in text


def test_bad_arguments() -> None:
    with pytest.raises(InputError):
        evaluate_perception(scenes=0)
    with pytest.raises(InputError):
        evaluate_perception(scenes=2, seed=-1)

"""The control benchmark's closed loop keeps every limit and agrees with quadprog."""

from __future__ import annotations

import json

import pytest

from vendemmia.bench.control import run_control_benchmark
from vendemmia.cli import main
from vendemmia.errors import InputError

REQUIRED = {
    "tick_median_us",
    "tick_p99_us",
    "osqp_cascade_median_us",
    "quadprog_cascade_median_us",
    "max_level_disagreement",
    "n_dof",
    "ticks",
    "reference_tick_median_us",
}


def test_short_run_respects_limits_and_matches_the_exact_baseline():
    figures = run_control_benchmark(ticks=200, seed=1)
    assert REQUIRED <= figures.keys()
    assert figures["n_dof"] == 21 and figures["ticks"] == 200
    assert figures["max_position_limit_violation"] == 0.0
    assert figures["max_velocity_limit_violation"] <= 1e-12
    assert figures["degraded_ticks"] == 0
    assert figures["max_level_disagreement"] < 1e-6  # against quadprog, an exact solver
    # Most ticks are settled by the exact active-set check, and those were compared too.
    assert figures["ticks_settled_by_active_set_check"] >= 0.9 * figures["ticks"]
    assert figures["engine"] == "compiled"
    assert figures["reference_tick_median_us"] > 0.0


def test_cli_writes_the_json(tmp_path, capsys):
    path = tmp_path / "control.json"
    assert main(["bench", "control", "--ticks", "120", "--json", str(path)]) == 0
    assert "full tick" in capsys.readouterr().out
    assert REQUIRED <= json.loads(path.read_text()).keys()


def test_too_few_ticks_is_refused():
    with pytest.raises(InputError, match="ticks"):
        run_control_benchmark(ticks=10)
    assert main(["bench", "control", "--ticks", "10"]) == 2

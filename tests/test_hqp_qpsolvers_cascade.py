"""Tests of vendemmia.hqp.qpsolvers_cascade: the plain qpsolvers baseline agrees with the
DAQP solver (quadprog tightly, OSQP loosely)."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.hqp import HierarchicalSolver, Level
from vendemmia.hqp.qpsolvers_cascade import solve_cascade

pytest.importorskip("qpsolvers")

N = 21


def random_instance(rng: np.random.Generator, conflict: bool):
    """Three levels of 1–6 random rows (equalities and inequalities, row scales in [0.25, 4])
    satisfied by a common point inside a box that contains 0; with ``conflict``, one level
    also gets a row that contradicts a row above it or the box (so it is infeasible)."""
    lo, hi = -rng.uniform(0.2, 2.0, N), rng.uniform(0.2, 2.0, N)
    x_feasible = rng.uniform(0.2, 0.8, N) * (hi - lo) + lo
    levels = []
    for index in range(3):
        rows = int(rng.integers(1, 7))
        m_e = int(rng.integers(0, rows + 1))
        A = rng.standard_normal((m_e, N)) * rng.uniform(0.25, 4.0, (m_e, 1))
        C = rng.standard_normal((rows - m_e, N)) * rng.uniform(0.25, 4.0, (rows - m_e, 1))
        cx = C @ x_feasible
        lower = cx - rng.uniform(0.01, 1.0, cx.size)
        upper = cx + rng.uniform(0.01, 1.0, cx.size)
        lower[rng.random(cx.size) < 0.3] = -np.inf
        b = A @ x_feasible
        if conflict and index == 1 + int(rng.integers(0, 2)):
            if levels and levels[0].eq_matrix is not None and rng.random() < 0.5:
                row = levels[0].eq_matrix[0]  # contradicts the first level
                target = row @ x_feasible + 1.0
            else:
                row = np.zeros(N)
                row[int(rng.integers(0, N))] = 1.0  # out of the box's reach
                target = hi[row > 0][0] + 0.5
            A = np.vstack([A, row])
            b = np.append(b, target)
        levels.append(
            Level(
                f"L{index}",
                eq_matrix=A if A.shape[0] else None,
                eq_target=b if A.shape[0] else None,
                ineq_matrix=C if C.shape[0] else None,
                ineq_lower=lower if C.shape[0] else None,
                ineq_upper=upper if C.shape[0] else None,
            )
        )
    return levels, lo, hi


def _half_squares(norms) -> np.ndarray:
    return 0.5 * np.asarray(norms) ** 2


def test_quadprog_cascade_agrees_tightly() -> None:
    pytest.importorskip("quadprog")
    rng = np.random.default_rng(11)
    solver = HierarchicalSolver(N)
    n_infeasible = 0
    for index in range(150):
        levels, lo, hi = random_instance(rng, conflict=bool(index % 3 == 0))
        ours = solver.solve(levels, lo, hi)
        theirs = solve_cascade(levels, lo, hi, solver="quadprog")
        assert ours.ok and not any(theirs.failed), index
        want = _half_squares([r.slack_norm for r in ours.levels])
        got = _half_squares(theirs.slack_norms)
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9, err_msg=str(index))
        n_infeasible += bool(want.max() > 1e-8)
        assert np.all(theirs.x >= lo) and np.all(theirs.x <= hi)
    assert n_infeasible >= 40  # the comparison covers relaxed levels too


def test_osqp_cascade_agrees_loosely() -> None:
    """OSQP (ADMM, tolerances 1e-7, polished) is inexact: its per-level errors, of the order
    of its tolerance, are carried down the cascade by the holds and can grow there. The slack
    values are compared to 2 % relative (plus 1e-4 absolute), and some of its solves may end
    "solved inaccurate", which the cascade reports as failed levels."""
    pytest.importorskip("osqp")
    rng = np.random.default_rng(12)
    solver = HierarchicalSolver(N)
    n_compared = 0
    for index in range(30):
        levels, lo, hi = random_instance(rng, conflict=bool(index % 3 == 0))
        ours = solver.solve(levels, lo, hi)
        theirs = solve_cascade(levels, lo, hi, solver="osqp")
        if any(theirs.failed):
            continue
        want = _half_squares([r.slack_norm for r in ours.levels])
        np.testing.assert_allclose(
            _half_squares(theirs.slack_norms), want, rtol=2e-2, atol=1e-4, err_msg=str(index)
        )
        n_compared += 1
    assert n_compared >= 25


def test_cascade_known_case_and_failure_flags() -> None:
    e0 = np.eye(N)[:1]
    levels = [Level("high", e0, [1.0]), Level("low", e0, [-1.0])]
    result = solve_cascade(levels, -10 * np.ones(N), 10 * np.ones(N), solver="quadprog")
    assert result.x[0] == pytest.approx(1.0, abs=1e-8)
    assert result.slack_norms[0] == pytest.approx(0.0, abs=1e-8)
    assert result.slack_norms[1] == pytest.approx(2.0, abs=1e-8)
    assert result.failed == (False, False)


def test_cascade_validation() -> None:
    level = Level("task", np.eye(N)[:1], [0.0])
    box = (-np.ones(N), np.ones(N))
    with pytest.raises(InputError) as info:
        solve_cascade([level], *box, solver="cvxopt")
    assert info.value.field == "solver"
    with pytest.raises(InputError) as info:
        solve_cascade([level], np.ones(N), -np.ones(N))
    assert info.value.field == "lower"
    with pytest.raises(InputError) as info:
        solve_cascade([level, Level("narrow", np.eye(3), np.zeros(3))], *box)
    assert info.value.field == "level 'narrow'"
    with pytest.raises(InputError):
        solve_cascade([], *box)

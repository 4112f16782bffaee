"""Tests of vendemmia.hqp.HierarchicalSolver (the DAQP cascade of paper Eq. 4).

The main test checks lexicographic optimality on random hierarchies against an independent
reference written here, which uses neither DAQP nor any code of the package: quadprog
(Goldfarb–Idnani, an exact active-set method) on each level's slack QP, the higher levels
held exactly in the space of their optimal residuals by a null-space parametrisation.
"""

from __future__ import annotations

import math

import daqp
import numpy as np
import pytest
import quadprog

import vendemmia.hqp.fallbacks as fallbacks_module
import vendemmia.hqp.solver as solver_module
from vendemmia.errors import InputError
from vendemmia.hqp import HierarchicalSolver, HqpResult, Level, LevelReport, LevelStatus

N = 21
REL_TOL = 1e-6
ABS_TOL = 1e-9

# ---------------------------------------------------------------------------------------------
# Independent reference
# ---------------------------------------------------------------------------------------------

# quadprog needs a positive definite Hessian: a Tikhonov weight of 1e-12 times the mean
# curvature. It biases an optimal value by at most ½ε‖x‖² (about 1e-10 here), far below the
# tolerance; the values agree with those at 1e-11 to ~1e-9 relative.
REF_EPS = 1e-12
# quadprog satisfies its own constraints to ~1e-12 only, and the next level starts from that
# point: without a margin on the held inequality bands and the box, a feasible next level can
# look infeasible to it. A margin moves an optimum by ~multiplier × margin at most; the wider
# one is a retry for the rare degenerate level that still fails.
REF_MARGINS = (1e-10, 1e-8)
# A held inequality row violated by more than this (relative) is pinned at its value: on the
# optimal set of its level it cannot move (moving it towards its band would shrink the
# optimal slack), so it joins the equalities.
REF_PINNED = 1e-7


def _null_space(rows: np.ndarray) -> np.ndarray:
    """Orthonormal basis (columns) of the null space of ``rows``."""
    if rows.shape[0] == 0:
        return np.eye(rows.shape[1])
    _, sing, vt = np.linalg.svd(rows)
    rank = int(np.sum(sing > 1e-10 * max(sing[0], 1.0)))
    return vt[rank:].T


def _level_value(level: dict, x: np.ndarray) -> float:
    """½‖A x − b‖² + ½‖dist(C x, [l, u])‖² of a level (dict form) at x."""
    value = 0.0
    if level["A"] is not None:
        r = level["A"] @ x - level["b"]
        value += 0.5 * float(r @ r)
    if level["C"] is not None:
        cx = level["C"] @ x
        w = np.clip(cx, level["l"], level["u"]) - cx
        value += 0.5 * float(w @ w)
    return value


def _rows_ge(rows: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """``(M, c)`` with ``M z ≥ c`` for ``lower ≤ rows z ≤ upper``, infinite sides dropped."""
    lo_ok, up_ok = np.isfinite(lower), np.isfinite(upper)
    return np.vstack([rows[lo_ok], -rows[up_ok]]), np.concatenate([lower[lo_ok], -upper[up_ok]])


def reference_cascade(levels: list[dict], lo: np.ndarray, hi: np.ndarray) -> list[float]:
    """Optimal ½‖w_i‖² of every level, by quadprog, each level held exactly below it."""
    n = lo.shape[0]
    eq_rows: list[np.ndarray] = []  # fixed directions: A_k x = A_k x*_k
    band_rows: list[np.ndarray] = []  # held inequality rows (not pinned) and their bands
    band_lo: list[np.ndarray] = []
    band_hi: list[np.ndarray] = []
    x = np.zeros(n)
    values = []
    for level in levels:
        # x = x_prev + N y keeps every fixed direction at its value exactly.
        basis = _null_space(np.vstack(eq_rows)) if eq_rows else np.eye(n)
        d = basis.shape[1]
        m_i = 0 if level["C"] is None else level["C"].shape[0]
        if d + m_i:
            G = np.zeros((d + m_i, d + m_i))
            a = np.zeros(d + m_i)
            G[d:, d:] = np.eye(m_i)
            if level["A"] is not None:
                AN = level["A"] @ basis
                G[:d, :d] = AN.T @ AN
                a[:d] = AN.T @ (level["b"] - level["A"] @ x)
            eps = REF_EPS * max(1.0, float(np.trace(G[:d, :d])) / max(d, 1))
            G[:d, :d] += eps * np.eye(d)
            a[:d] -= eps * (basis.T @ x)
            y = None
            for margin in REF_MARGINS:
                blocks = [
                    _rows_ge(
                        np.hstack([basis, np.zeros((n, m_i))]), lo - x - margin, hi - x + margin
                    )
                ]
                if m_i:
                    C = level["C"]
                    blocks.append(
                        _rows_ge(
                            np.hstack([C @ basis, np.eye(m_i)]),
                            level["l"] - C @ x,
                            level["u"] - C @ x,
                        )
                    )
                if band_rows:
                    R = np.vstack(band_rows)
                    blocks.append(
                        _rows_ge(
                            np.hstack([R @ basis, np.zeros((R.shape[0], m_i))]),
                            np.concatenate(band_lo) - R @ x - margin,
                            np.concatenate(band_hi) - R @ x + margin,
                        )
                    )
                M = np.vstack([b[0] for b in blocks])
                c = np.concatenate([b[1] for b in blocks])
                nonzero = np.linalg.norm(M, axis=1) > 1e-12  # rows constant in y: satisfied
                assert np.all(c[~nonzero] <= 1e-9)
                if not nonzero.any():
                    y = np.linalg.solve(G, a)
                    break
                try:
                    y = quadprog.solve_qp(G, a, M[nonzero].T, c[nonzero], 0)[0]
                    break
                except ValueError:  # "constraints are inconsistent": rounding, retry wider
                    continue
            assert y is not None, "the reference failed"
            x = x + basis @ y[:d]
        values.append(_level_value(level, x))
        if level["A"] is not None:
            eq_rows.append(level["A"])
        if level["C"] is not None:
            C = level["C"]
            cx = C @ x
            w = np.clip(cx, level["l"], level["u"]) - cx
            pinned = np.abs(w) > REF_PINNED * (1.0 + np.abs(cx))
            eq_rows.append(C[pinned])
            band_rows.append(C[~pinned])
            band_lo.append((level["l"] - w)[~pinned])
            band_hi.append((level["u"] - w)[~pinned])
    return values


# ---------------------------------------------------------------------------------------------
# Random hierarchies
# ---------------------------------------------------------------------------------------------


def _append(level: dict, key: str, row: np.ndarray, *values: float) -> None:
    """Append one row (equality: key 'A', one value; inequality: key 'C', two) to a level."""
    fields = ("A", "b") if key == "A" else ("C", "l", "u")
    if level[key] is None:
        level[fields[0]] = row[None, :]
        for name, value in zip(fields[1:], values, strict=True):
            level[name] = np.array([value])
    else:
        level[fields[0]] = np.vstack([level[fields[0]], row])
        for name, value in zip(fields[1:], values, strict=True):
            level[name] = np.append(level[name], value)


def random_hierarchy(rng: np.random.Generator, conflict: bool, n: int = N):
    """Three levels of 1–6 random rows (a mix of equalities and inequalities, row scales
    spread over [0.25, 4]) that a common point strictly inside the box satisfies, and a box
    containing 0 with some infinite sides. With ``conflict``, one level gets a conflict that
    makes it infeasible: a copy of a row above it (or of its own) with another target, a
    target or band out of the box's reach, or more equality rows than variables."""
    lo = -rng.uniform(0.2, 2.0, n)
    hi = rng.uniform(0.2, 2.0, n)
    lo[rng.random(n) < 0.1] = -np.inf
    hi[rng.random(n) < 0.1] = np.inf
    inner_lo, inner_hi = np.maximum(lo, -1.0), np.minimum(hi, 1.0)
    x_feasible = inner_lo + (inner_hi - inner_lo) * rng.uniform(0.2, 0.8, n)
    levels = []
    for _ in range(3):
        rows = int(rng.integers(1, 7))
        m_e = int(rng.integers(0, rows + 1))
        m_i = rows - m_e
        level = {"A": None, "b": None, "C": None, "l": None, "u": None}
        if m_e:
            level["A"] = rng.standard_normal((m_e, n)) * rng.uniform(0.25, 4.0, (m_e, 1))
            level["b"] = level["A"] @ x_feasible
        if m_i:
            C = rng.standard_normal((m_i, n)) * rng.uniform(0.25, 4.0, (m_i, 1))
            cx = C @ x_feasible
            level["C"] = C
            level["l"] = (
                cx - rng.uniform(0.01, 1.0, m_i) - 2.0 * rng.random(m_i) * (rng.random(m_i) < 0.5)
            )
            level["u"] = cx + rng.uniform(0.01, 2.0, m_i)
            level["l"][rng.random(m_i) < 0.25] = -np.inf
            level["u"][rng.random(m_i) < 0.25] = np.inf
        levels.append(level)
    if conflict:
        j = int(rng.integers(0, 3))
        level = levels[j]
        kind = int(rng.integers(0, 4))
        i = int(rng.integers(0, n))
        unit = np.zeros(n)
        unit[i] = rng.uniform(0.5, 3.0)
        sources = [lv for lv in levels[: j + 1] if lv["A"] is not None]
        if kind == 0 and sources:  # a (scaled) copy of an equality row, another target
            src = sources[int(rng.integers(0, len(sources)))]
            row = src["A"][int(rng.integers(0, src["A"].shape[0]))] * rng.uniform(0.5, 2.0)
            shift = rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 2.0) * np.linalg.norm(row)
            _append(level, "A", row, row @ x_feasible + shift)
        elif kind in (0, 1):  # an equality target out of the box's reach
            if np.isfinite(hi[i]):
                _append(level, "A", unit, unit[i] * (hi[i] + rng.uniform(0.1, 1.0)))
            elif np.isfinite(lo[i]):
                _append(level, "A", unit, unit[i] * (lo[i] - rng.uniform(0.1, 1.0)))
            else:  # unbounded variable: two contradicting targets
                _append(level, "A", unit, 0.0)
                _append(level, "A", unit, unit[i])
        elif kind == 2:  # an inequality band out of the box's reach
            if np.isfinite(hi[i]):
                _append(level, "C", unit, unit[i] * (hi[i] + rng.uniform(0.1, 1.0)), np.inf)
            elif np.isfinite(lo[i]):
                _append(level, "C", unit, -np.inf, unit[i] * (lo[i] - rng.uniform(0.1, 1.0)))
            else:
                _append(level, "C", unit, unit[i], 2.0 * unit[i])
                _append(level, "C", unit, -2.0 * unit[i], -unit[i])
        else:  # more equality rows than variables, random targets
            for _ in range(n + 3):
                _append(level, "A", rng.standard_normal(n), 3.0 * rng.standard_normal())
    return levels, lo, hi


def as_levels(levels: list[dict]) -> list[Level]:
    return [
        Level(
            f"L{index}",
            eq_matrix=lv["A"],
            eq_target=lv["b"],
            ineq_matrix=lv["C"],
            ineq_lower=lv["l"],
            ineq_upper=lv["u"],
        )
        for index, lv in enumerate(levels)
    ]


def half_square(report: LevelReport) -> float:
    return 0.5 * report.slack_norm**2


# ---------------------------------------------------------------------------------------------
# 1. Lexicographic optimality
# ---------------------------------------------------------------------------------------------


def test_lexicographic_optimality_against_exact_reference() -> None:
    rng = np.random.default_rng(20240611)
    solver = HierarchicalSolver(N)  # one solver throughout: warm starts from unrelated problems
    n_instances = 1200
    n_conflict = n_infeasible = n_failed = 0
    for index in range(n_instances):
        conflict = bool(rng.random() < 0.25)
        n_conflict += conflict
        levels, lo, hi = random_hierarchy(rng, conflict)
        expected = reference_cascade(levels, lo, hi)
        n_infeasible += max(expected) > 1e-8
        result = solver.solve(as_levels(levels), lo, hi)

        assert np.all(np.isfinite(result.x))
        assert np.all(result.x >= lo - 1e-9) and np.all(result.x <= hi + 1e-9)
        # DAQP may still fail on a degenerate level (none did in 28 800 such hierarchies):
        # then that level and those below it are not compared, but the levels above it
        # must be intact.
        statuses = [report.status for report in result.levels]
        last = statuses.index(LevelStatus.SOLVER_FAILED) if not result.ok else len(levels)
        n_failed += not result.ok
        for k in range(last):
            want = expected[k]
            tol = REL_TOL * abs(want) + ABS_TOL
            # The final x (the solution of the lowest level) degrades no higher level.
            assert _level_value(levels[k], result.x) <= want + tol, (index, k)
            report = result.levels[k]
            got = half_square(report)
            assert abs(got - want) <= tol, (index, k, got, want)
            if want > 1e-6:
                assert report.status is LevelStatus.RELAXED, (index, k)
            if want < 1e-16:
                assert report.status is LevelStatus.OPTIMAL, (index, k, report)
    assert n_failed <= 2
    # About a quarter of the instances conflict, and exactly those are infeasible.
    assert 0.2 * n_instances <= n_conflict <= 0.3 * n_instances
    assert n_infeasible == n_conflict


# ---------------------------------------------------------------------------------------------
# 2. Known analytic cases
# ---------------------------------------------------------------------------------------------

WIDE = (-100.0 * np.ones(N), 100.0 * np.ones(N))


def test_single_full_rank_equality_level_gives_inverse() -> None:
    rng = np.random.default_rng(1)
    A = 3.0 * np.eye(N) + 0.3 * rng.standard_normal((N, N))  # well conditioned: the
    b = rng.standard_normal(N)  # Tikhonov bias ε/σ_min² is negligible
    result = HierarchicalSolver(N).solve([Level("task", A, b)], *WIDE)
    np.testing.assert_allclose(result.x, np.linalg.solve(A, b), rtol=1e-8, atol=1e-9)
    assert result.levels[0].status is LevelStatus.OPTIMAL
    assert result.levels[0].slack_norm < 1e-7
    assert result.ok


def test_underdetermined_level_gives_minimum_norm_solution() -> None:
    rng = np.random.default_rng(2)
    A = rng.standard_normal((5, N))
    b = rng.standard_normal(5)
    result = HierarchicalSolver(N).solve([Level("task", A, b)], *WIDE)
    # Along the null space of A only ε = 1e-9 curves the cost: DAQP (which inverts the
    # Cholesky factor of H, of condition ~1/ε) resolves x there to ~1e-6 only.
    np.testing.assert_allclose(result.x, np.linalg.pinv(A) @ b, atol=1e-5)
    np.testing.assert_allclose(A @ result.x, b, atol=1e-8)


def test_conflicting_lower_level_yields_entirely() -> None:
    e0 = np.eye(N)[:1]
    levels = [Level("high", e0, [1.0]), Level("low", e0, [-1.0])]
    result = HierarchicalSolver(N).solve(levels, *WIDE)
    assert result.x[0] == pytest.approx(1.0, abs=1e-8)
    np.testing.assert_allclose(result.x[1:], 0.0, atol=1e-8)
    high, low = result.levels
    assert high.status is LevelStatus.OPTIMAL and high.slack_norm < 1e-8
    assert low.status is LevelStatus.RELAXED
    assert low.slack_norm == pytest.approx(2.0, abs=1e-8)
    assert low.equality_residual_norm == pytest.approx(2.0, abs=1e-8)


def test_lower_level_uses_only_the_remaining_freedom() -> None:
    # High: x0 + x1 = 2. Low: x0 = 3, x1 = -1 conflicts with it only along x0 + x1.
    high = Level("high", [[1.0, 1.0] + [0.0] * (N - 2)], [2.0])
    low_rows = np.eye(N)[:2]
    low = Level("low", low_rows, [3.0, -1.0])
    result = HierarchicalSolver(N).solve([high, low], *WIDE)
    assert result.x[0] + result.x[1] == pytest.approx(2.0, abs=1e-8)
    # Projected onto x0 + x1 = 2 the target (3, -1) becomes (3, -1) + (0, 0): it lies on it.
    np.testing.assert_allclose(result.x[:2], [3.0, -1.0], atol=1e-7)
    assert result.levels[1].status is LevelStatus.OPTIMAL


def test_inequality_level_inside_the_box_has_zero_slack() -> None:
    rng = np.random.default_rng(3)
    C = rng.standard_normal((6, N))
    x_inside = rng.uniform(-0.5, 0.5, N)
    cx = C @ x_inside
    level = Level("band", ineq_matrix=C, ineq_lower=cx - 0.1, ineq_upper=cx + 0.1)
    result = HierarchicalSolver(N).solve([level], -np.ones(N), np.ones(N))
    report = result.levels[0]
    assert report.status is LevelStatus.OPTIMAL
    assert report.slack_norm < 1e-9
    assert report.equality_residual_norm == 0.0
    assert np.all(C @ result.x >= cx - 0.1 - 1e-9) and np.all(C @ result.x <= cx + 0.1 + 1e-9)


def test_one_sided_inequality_is_inactive_at_the_origin() -> None:
    level = Level("upper only", ineq_matrix=np.eye(N)[:3], ineq_upper=[1.0, 2.0, 3.0])
    result = HierarchicalSolver(N).solve([level], *WIDE)
    np.testing.assert_allclose(result.x, 0.0, atol=1e-9)
    assert result.levels[0].slack_norm < 1e-12


def test_equality_and_inequality_slacks_are_weighed_equally() -> None:
    # x0 = 2 (equality) against x0 <= 0 (inequality): the compromise is x0 = 1.
    e0 = np.eye(N)[:1]
    level = Level("mixed", eq_matrix=e0, eq_target=[2.0], ineq_matrix=e0, ineq_upper=[0.0])
    result = HierarchicalSolver(N).solve([level], *WIDE)
    assert result.x[0] == pytest.approx(1.0, abs=1e-7)
    report = result.levels[0]
    assert report.equality_residual_norm == pytest.approx(1.0, abs=1e-7)
    assert report.inequality_violation_norm == pytest.approx(1.0, abs=1e-7)
    assert report.slack_norm == pytest.approx(math.sqrt(2.0), abs=1e-7)
    assert report.status is LevelStatus.RELAXED


def test_box_is_always_satisfied() -> None:
    rng = np.random.default_rng(4)
    solver = HierarchicalSolver(N)
    for _ in range(200):
        lo = -rng.uniform(0.0, 1.0, N)
        hi = rng.uniform(0.0, 1.0, N)
        lo[rng.random(N) < 0.1] = -np.inf
        hi[rng.random(N) < 0.1] = np.inf
        fixed = rng.random(N) < 0.05  # a locked joint: lower == upper
        lo[fixed] = hi[fixed] = rng.uniform(-0.5, 0.5, int(fixed.sum()))
        levels = [
            Level("far", rng.standard_normal((4, N)), 20.0 * rng.standard_normal(4)),
            Level("all", np.eye(N), 5.0 * rng.standard_normal(N)),
        ]
        x = solver.solve(levels, lo, hi).x
        assert np.all(x >= lo - 1e-9) and np.all(x <= hi + 1e-9)
        np.testing.assert_array_equal(x[fixed], lo[fixed])


def test_target_outside_the_box_is_clipped() -> None:
    result = HierarchicalSolver(N).solve(
        [Level("far", np.eye(N), 5.0 * np.ones(N))], -np.ones(N), np.ones(N)
    )
    np.testing.assert_allclose(result.x, 1.0, atol=1e-9)
    assert result.levels[0].slack_norm == pytest.approx(4.0 * math.sqrt(N), rel=1e-9)


def test_lower_levels_move_held_rows_by_at_most_the_hold_tolerance() -> None:
    rng = np.random.default_rng(5)
    high = Level("high", rng.standard_normal((20, N)), 30.0 * rng.standard_normal(20))
    low = Level("low", np.eye(N), 10.0 * rng.standard_normal(N))
    lo, hi = -np.ones(N), np.ones(N)
    solver = HierarchicalSolver(N)
    alone = solver.solve([high], lo, hi)
    both = solver.solve([high, low], lo, hi)
    moved = np.abs(high.eq_matrix @ (both.x - alone.x)) / np.linalg.norm(high.eq_matrix, axis=1)
    assert moved.max() <= 2e-9
    assert both.levels[0].slack_norm == pytest.approx(alone.levels[0].slack_norm, rel=1e-9)


def test_equalities_written_as_two_sided_inequalities_behave_as_equalities() -> None:
    """Rows with l == u are held as thinly as equality rows; here they are dependent (25 rows
    on 21 variables) and conflicting, the case that trips DAQP without the stiffness term."""
    rng = np.random.default_rng(8)
    lo, hi = -np.ones(N), np.ones(N)
    solver = HierarchicalSolver(N)
    for _ in range(40):
        C = rng.standard_normal((25, N))
        c = 3.0 * rng.standard_normal(25)
        below = [
            Level("mid", rng.standard_normal((3, N)), rng.standard_normal(3)),
            Level("low", np.eye(N), rng.standard_normal(N)),
        ]
        as_ineq = solver.solve(
            [Level("top", ineq_matrix=C, ineq_lower=c, ineq_upper=c), *below], lo, hi
        )
        as_eq = HierarchicalSolver(N).solve([Level("top", C, c), *below], lo, hi)
        assert as_ineq.ok and as_eq.ok
        for a, b in zip(as_ineq.levels, as_eq.levels, strict=True):
            assert a.slack_norm == pytest.approx(b.slack_norm, rel=1e-6, abs=1e-9)


def test_large_conflicting_task_pinned_against_the_box() -> None:
    """The shape of the robot controller's hierarchy in its worst moments: a nonholonomic
    row, then a 12-row task of Jacobian-times-gain rows (norms up to 2e4) whose targets are
    far out of reach, so that it is relaxed and pinned against a tight box; then two more
    rows and a posture task. Such levels are degenerate (more active constraints than
    variables) and make DAQP fail in its plain mode; the fallbacks must solve every one of
    them, keep the satisfied top row held to ~δ and the box exact."""
    rng = np.random.default_rng(9)
    solver = HierarchicalSolver(N)
    for _ in range(300):
        base = np.zeros(N)
        base[:3] = rng.standard_normal(3)
        J = rng.standard_normal((12, N)) * rng.uniform(1e3, 2e4, (12, 1))
        levels = [
            Level("base", base[None], [0.0]),
            Level("interaction", J, J @ rng.uniform(-3.0, 3.0, N)),
            Level("gaze", rng.standard_normal((2, N)), rng.standard_normal(2)),
            Level("posture", np.eye(N), rng.uniform(-1.0, 1.0, N)),
        ]
        lo, hi = -rng.uniform(0.05, 1.0, N), rng.uniform(0.05, 1.0, N)
        result = solver.solve(levels, lo, hi)
        assert result.ok, [r.status for r in result.levels]
        assert result.levels[0].status is LevelStatus.OPTIMAL
        assert result.levels[1].status is LevelStatus.RELAXED
        assert abs(base @ result.x) / np.linalg.norm(base) <= 1e-8
        assert np.all(result.x >= lo) and np.all(result.x <= hi)


def test_no_levels_returns_the_origin_clipped_into_the_box() -> None:
    lo = np.full(N, 0.5)
    result = HierarchicalSolver(N).solve([], lo, np.ones(N))
    np.testing.assert_array_equal(result.x, lo)
    assert result.levels == () and result.ok


def test_workspaces_follow_changing_dimensions_and_repeat_exactly() -> None:
    rng = np.random.default_rng(6)
    solver = HierarchicalSolver(N)
    lo, hi = -np.ones(N), np.ones(N)
    for rows in (3, 7, 3, 12, 1):
        levels = [
            Level("a", rng.standard_normal((rows, N)), rng.standard_normal(rows)),
            Level(
                "b",
                ineq_matrix=rng.standard_normal((2, N)),
                ineq_lower=[-0.1, 0.2],
                ineq_upper=[0.1, 0.3],
            ),
            Level("c", np.eye(N), rng.standard_normal(N)),
        ]
        first = solver.solve(levels, lo, hi)
        again = solver.solve(levels, lo, hi)
        fresh = HierarchicalSolver(N).solve(levels, lo, hi)
        np.testing.assert_allclose(again.x, first.x, atol=1e-9)
        np.testing.assert_allclose(fresh.x, first.x, atol=1e-7)
        assert [r.name for r in first.levels] == ["a", "b", "c"]


def test_result_types() -> None:
    result = HierarchicalSolver(N).solve([Level("only", np.eye(N)[:2], [0.1, 0.2])], *WIDE)
    assert isinstance(result, HqpResult)
    assert isinstance(result.levels, tuple) and isinstance(result.levels[0], LevelReport)
    assert result.report("only") is result.levels[0]
    assert result.levels[0].iterations >= 0 and result.levels[0].solve_time_s > 0.0
    with pytest.raises(KeyError):
        result.report("missing")


def test_a_certified_result_reports_its_levels_from_their_norms() -> None:
    # A tick settled by the active-set check keeps its levels' norms and makes the reports
    # when they are asked for: the same reports as made at once, and the same every time.
    x = np.arange(3.0)
    tol = 1e-6
    norms2 = [[1e-14, 4.0], [9.0, 16.0]]  # slack 1e-7 (within tol × 3), slack 3 (relaxed)
    result = HqpResult.from_norms(x, ("a", "b"), norms2, tol, 2e-6)
    assert result.x is x
    a, b = result.levels
    assert a == LevelReport("a", LevelStatus.OPTIMAL, 1e-7, 1e-7, 0.0, 0, 2e-6)
    assert b == LevelReport("b", LevelStatus.RELAXED, 3.0, 3.0, 0.0, 0, 2e-6)
    assert result.levels is result.levels and result.ok
    assert result.report("b") is b
    eager = HqpResult(x, (a, b))
    assert eager.levels == result.levels
    with pytest.raises(AttributeError, match="immutable"):
        result.x = x  # type: ignore[misc]
    # The solver's check settles a repeated hierarchy and reports through it.
    solver = HierarchicalSolver(N)
    level = Level("only", np.eye(N)[:2], [0.1, 0.2])
    solver.solve([level], *WIDE)
    settled = solver.solve([level], *WIDE)
    assert settled.levels[0].iterations == 0 and settled.levels[0].status is LevelStatus.OPTIMAL


# ---------------------------------------------------------------------------------------------
# 3. Failure handling and validation
# ---------------------------------------------------------------------------------------------


def _failing_daqp(monkeypatch: pytest.MonkeyPatch, n_vars: int | None, mode: str) -> None:
    """Make every DAQP workspace with ``n_vars`` variables (``None``: all of them) fail,
    the solver's fallbacks included (the exact null-space one for the levels of that many
    QP variables): exitflag -1, or NaNs with exitflag 1."""
    real_model = daqp.Model

    class FailingModel:
        def __init__(self) -> None:
            self._model = real_model()
            self._fail = False

        @property
        def settings(self):
            return self._model.settings

        @settings.setter
        def settings(self, value) -> None:
            self._model.settings = value

        def setup(self, H, f, A, bupper, blower, sense, **kwargs):
            self._fail = n_vars is None or H.shape[0] == n_vars
            return self._model.setup(H, f, A, bupper, blower, sense, **kwargs)

        def update(self, **kwargs):
            if "H" in kwargs:
                self._fail = n_vars is None or kwargs["H"].shape[0] == n_vars
            return self._model.update(**kwargs)

        def solve(self):
            x, fval, flag, info = self._model.solve()
            if self._fail:
                if mode == "nan":
                    return np.full_like(x, np.nan), fval, 1, info
                return x, fval, -1, info
            return x, fval, flag, info

    monkeypatch.setattr(solver_module.daqp, "Model", FailingModel)
    real_fallback = fallbacks_module.solve_in_null_space

    def failing_fallback(level, *args):
        if n_vars is None or level.n + level.n_ineq == n_vars:
            return None, "failing on purpose"
        return real_fallback(level, *args)

    monkeypatch.setattr(fallbacks_module, "solve_in_null_space", failing_fallback)


def _three_levels() -> list[Level]:
    """Three levels; only the second has an inequality row, hence N + 1 QP variables."""
    rng = np.random.default_rng(7)
    return [
        Level("first", rng.standard_normal((3, N)), rng.standard_normal(3)),
        Level(
            "second",
            rng.standard_normal((4, N)),
            rng.standard_normal(4),
            ineq_matrix=rng.standard_normal((1, N)),
            ineq_upper=[-0.2],
        ),
        Level("third", np.eye(N), rng.standard_normal(N)),
    ]


@pytest.mark.parametrize("mode", ["flag", "nan"])
def test_failed_second_level_keeps_first_solution(
    monkeypatch: pytest.MonkeyPatch, mode: str
) -> None:
    first, second, third = _three_levels()
    lo, hi = -np.ones(N), np.ones(N)
    only_first = HierarchicalSolver(N).solve([first], lo, hi).x
    first_and_third = HierarchicalSolver(N).solve([first, third], lo, hi)

    _failing_daqp(monkeypatch, n_vars=N + 1, mode=mode)  # the second level only
    solver = HierarchicalSolver(N)
    two = solver.solve([first, second], lo, hi)
    assert not two.ok
    assert [r.status for r in two.levels] == [LevelStatus.OPTIMAL, LevelStatus.SOLVER_FAILED]
    assert np.all(np.isfinite(two.x))
    np.testing.assert_allclose(two.x, only_first, atol=1e-9)
    # Its report describes the kept iterate.
    eq_norm, ineq_norm = second.slack(two.x)
    assert two.levels[1].slack_norm == pytest.approx(math.hypot(eq_norm, ineq_norm), rel=1e-7)

    # With a third level the cascade goes on, nothing of the second level being held.
    three = solver.solve([first, second, third], lo, hi)
    assert three.levels[1].status is LevelStatus.SOLVER_FAILED
    assert three.levels[2].status is not LevelStatus.SOLVER_FAILED
    np.testing.assert_allclose(three.x, first_and_third.x, atol=1e-7)
    assert three.levels[2].slack_norm == pytest.approx(
        first_and_third.levels[1].slack_norm, rel=1e-7
    )


def test_failed_first_level_keeps_origin_clipped_into_box(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    first, _, _ = _three_levels()
    _failing_daqp(monkeypatch, n_vars=None, mode="flag")
    lo = np.full(N, -1.0)
    lo[:3] = 0.25  # the origin is outside the box on three coordinates
    result = HierarchicalSolver(N).solve([first], lo, np.ones(N))
    assert result.levels[0].status is LevelStatus.SOLVER_FAILED
    expected = np.clip(np.zeros(N), lo, 1.0)
    np.testing.assert_array_equal(result.x, expected)
    assert not result.ok


def test_solver_recovers_after_a_transient_failure(monkeypatch: pytest.MonkeyPatch) -> None:
    levels = _three_levels()
    lo, hi = -np.ones(N), np.ones(N)
    solver = HierarchicalSolver(N)
    good = solver.solve(levels, lo, hi)
    with monkeypatch.context() as patch:
        _failing_daqp(patch, n_vars=N + 1, mode="flag")
        solver.reset()  # workspaces are made afresh, from the failing DAQP
        assert not solver.solve(levels, lo, hi).ok
    again = solver.solve(levels, lo, hi)
    assert again.ok
    np.testing.assert_allclose(again.x, good.x, atol=1e-8)


def test_warm_start_failure_is_retried(monkeypatch: pytest.MonkeyPatch) -> None:
    """A warm workspace that fails once is replaced by a fresh one within the same solve."""
    levels = _three_levels()
    lo, hi = -np.ones(N), np.ones(N)
    solver = HierarchicalSolver(N)
    good = solver.solve(levels, lo, hi)
    second = solver._workspaces[2]  # two per level: the level as given, then equilibrated
    warm = second.model
    real_solve = warm.solve

    class OnceFailing:
        settings = warm.settings

        def update(self, **kwargs):
            return warm.update(**kwargs)

        def solve(self):
            x, fval, _, info = real_solve()
            return x, fval, -2, info  # cycling

    second.model = OnceFailing()
    result = solver.solve(levels, lo, hi)
    assert result.ok
    np.testing.assert_allclose(result.x, good.x, atol=1e-8)


def _error(call, *args, **kwargs) -> InputError:
    with pytest.raises(InputError) as info:
        call(*args, **kwargs)
    return info.value


def test_solve_validation_names_the_field() -> None:
    solver = HierarchicalSolver(N)
    level = Level("admittance", np.eye(N)[:2], [0.0, 0.0])
    lo, hi = -np.ones(N), np.ones(N)
    assert _error(solver.solve, [level], -np.ones(N - 1), hi).field == "lower"
    assert _error(solver.solve, [level], lo, np.ones((N, 1))).field == "upper"
    crossed = hi.copy()
    crossed[4] = -2.0
    error = _error(solver.solve, [level], lo, crossed)
    assert error.field == "lower" and "index 4" in str(error)
    nan_hi = hi.copy()
    nan_hi[2] = np.nan
    error = _error(solver.solve, [level], lo, nan_hi)
    assert error.field == "upper" and "NaN" in str(error)
    plus_inf_lo = lo.copy()
    plus_inf_lo[0] = np.inf
    assert _error(solver.solve, [level], plus_inf_lo, np.full(N, np.inf)).field == "lower"
    minus_inf_hi = hi.copy()
    minus_inf_hi[0] = -np.inf
    assert _error(solver.solve, [level], np.full(N, -np.inf), minus_inf_hi).field == "upper"
    assert _error(solver.solve, [level], ["a"] * N, hi).field == "lower"
    narrow = Level("narrow", np.eye(N - 1)[:2], [0.0, 0.0])
    error = _error(solver.solve, [level, narrow], lo, hi)
    assert error.field == "level 'narrow'" and str(N) in str(error)
    assert _error(solver.solve, [level, "not a level"], lo, hi).field == "levels[1]"


def test_infinite_box_sides_are_accepted() -> None:
    lo = np.full(N, -np.inf)
    hi = np.full(N, np.inf)
    target = np.arange(N, dtype=float)
    result = HierarchicalSolver(N).solve([Level("free", np.eye(N), target)], lo, hi)
    np.testing.assert_allclose(result.x, target, atol=1e-7)


def test_constructor_validation() -> None:
    assert _error(HierarchicalSolver, 0).field == "n"
    assert _error(HierarchicalSolver, 2.5).field == "n"
    assert _error(HierarchicalSolver, True).field == "n"
    assert _error(HierarchicalSolver, N, regularization=0.0).field == "regularization"
    assert _error(HierarchicalSolver, N, hold_tolerance=-1.0).field == "hold_tolerance"
    assert _error(HierarchicalSolver, N, primal_tolerance=np.nan).field == "primal_tolerance"
    assert _error(HierarchicalSolver, N, iteration_limit=0).field == "iteration_limit"

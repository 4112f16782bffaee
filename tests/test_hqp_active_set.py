"""Tests of vendemmia.hqp.active_set: the exact check of a guessed active set (Eq. 4).

Reference: the independent quadprog cascade of test_hqp_solver (no package code in it).
"""

from __future__ import annotations

import numpy as np

from test_hqp_solver import reference_cascade
from vendemmia.hqp import HierarchicalSolver, Level
from vendemmia.hqp.active_set import AT_LOWER, AT_UPPER, FREE, certify_equality_cascade

N = 20
REL_TOL = 1e-6
ABS_TOL = 1e-9
# The lowest level of these hierarchies sits below a relaxed level pinned against the box:
# the solver's Tikhonov term (ε = 1e-9, the same in the DAQP cascade) moves the held values
# of that level by O(ε), which the lowest level feels through its multipliers, ~1e-6
# relative for both the check and the DAQP cascade.
LOWEST_REL_TOL = 3e-6


def _equality_hierarchy(
    rng: np.random.Generator, n: int = N, spread: tuple = (1.0, 1.0, 1.0)
):
    """Three equality levels like a control tick's (6 + 8 + n rows), as dicts, and a box of
    ±0.5…2. The targets of level i come from a point of spread ``spread[i]``: beyond about
    1, they push some variables against the box."""
    lo = -rng.uniform(0.5, 2.0, n)
    hi = rng.uniform(0.5, 2.0, n)
    levels = []
    for rows, size in zip((6, 8, n), spread, strict=True):
        A = rng.standard_normal((rows, n)) * rng.uniform(0.5, 3.0, (rows, 1))
        if rows == n:  # a posture-like last level: identity plus a little coupling
            A = np.eye(n) + 0.1 * rng.standard_normal((n, n))
        b = A @ rng.normal(0.0, size, n) + rng.normal(0.0, 0.3, rows)
        levels.append({"A": A, "b": b, "C": None, "l": None, "u": None})
    return levels, lo, hi


def _perturbed(levels: list[dict], rng: np.random.Generator, size: float) -> list[dict]:
    """The next tick of a control loop: rows and targets moved a little."""
    out = []
    for lv in levels:
        A = lv["A"] + size * rng.standard_normal(lv["A"].shape)
        out.append({**lv, "A": A, "b": lv["b"] + size * rng.standard_normal(len(lv["b"]))})
    return out


def _stack(levels: list[dict]):
    rows = np.vstack([lv["A"] for lv in levels])
    targets = np.concatenate([lv["b"] for lv in levels])
    offsets = np.cumsum([0] + [len(lv["b"]) for lv in levels]).astype(np.int64)
    return rows, targets, offsets


def _values(levels: list[dict], x: np.ndarray) -> list[float]:
    return [0.5 * float(np.sum((lv["A"] @ x - lv["b"]) ** 2)) for lv in levels]


def test_a_slowly_changing_hierarchy_is_certified_and_exact() -> None:
    rng = np.random.default_rng(5)
    certified = checked = active = 0
    for _ in range(12):
        levels, lo, hi = _equality_hierarchy(rng)
        solver = HierarchicalSolver(N)
        for _ in range(25):
            levels = _perturbed(levels, rng, 0.01)
            as_levels = [Level(f"L{i}", eq_matrix=lv["A"], eq_target=lv["b"])
                         for i, lv in enumerate(levels)]
            result = solver.solve(as_levels, lo, hi)
            was_certified = all(r.iterations == 0 for r in result.levels)
            certified += was_certified
            checked += 1
            active += int(np.sum((result.x <= lo + 1e-12) | (result.x >= hi - 1e-12)))
            assert np.all(result.x >= lo) and np.all(result.x <= hi)
            if not was_certified:
                continue  # the DAQP cascade (tested in test_hqp_solver)
            expected = reference_cascade(levels, lo, hi)
            values = _values(levels, result.x)
            for k, want in enumerate(expected):
                rel = LOWEST_REL_TOL if k == len(expected) - 1 else REL_TOL
                tol = rel * abs(want) + ABS_TOL
                # The final point degrades no level, and each level's own optimum is right.
                assert values[k] <= want + tol, (k, values[k], want)
                assert abs(0.5 * result.levels[k].slack_norm ** 2 - want) <= tol
    # The check settled most ticks, and the box was really in play. (The fraction depends a
    # little on the CPU: the compiled sums are reassociated for its vector width; 0.69-0.72
    # seen on these machines.)
    assert certified >= 0.6 * checked
    assert active >= checked


def test_a_correct_guess_is_certified_with_the_reference_optimum() -> None:
    # The upper levels feasible, the lowest one pulling beyond the box: the held rows stay
    # independent (with dependent ones the multipliers are not unique, and the check leaves
    # such a level to DAQP).
    rng = np.random.default_rng(11)
    levels, lo, hi = _equality_hierarchy(rng, spread=(0.3, 0.3, 3.0))
    solver = HierarchicalSolver(N)
    first = solver.solve(
        [Level(f"L{i}", eq_matrix=lv["A"], eq_target=lv["b"]) for i, lv in enumerate(levels)],
        lo, hi,
    )
    assert any(r.iterations > 0 for r in first.levels)  # DAQP solved the first one
    assert (first.x <= lo + 1e-12).any() and (first.x >= hi - 1e-12).any()
    rows, targets, offsets = _stack(levels)
    guess = solver.check_buffers(3).guess.copy()  # the active sets the solve left
    x_levels, norms2 = np.empty((3, N)), np.empty((3, 2))
    done = certify_equality_cascade(
        rows, targets, offsets, 1e-9, 1e-9, lo, hi, guess, x_levels, norms2
    )
    assert done == 3
    expected = reference_cascade(levels, lo, hi)
    for k in range(3):
        assert abs(0.5 * norms2[k, 0] - expected[k]) <= REL_TOL * expected[k] + ABS_TOL
    np.testing.assert_allclose(x_levels[2], first.x, atol=1e-6)


def test_a_wrong_guess_is_corrected_or_left_to_the_qp() -> None:
    rng = np.random.default_rng(3)
    levels, lo, hi = _equality_hierarchy(rng)
    rows, targets, offsets = _stack(levels)
    expected = reference_cascade(levels, lo, hi)
    x_levels, norms2 = np.empty((3, N)), np.empty((3, 2))
    # Nothing active: every free variable beyond its bound gets fixed there, level by level.
    guess = np.full((3, N), FREE, dtype=np.int8)
    done = certify_equality_cascade(
        rows, targets, offsets, 1e-9, 1e-9, lo, hi, guess, x_levels, norms2
    )
    for k in range(done):  # whatever was certified is the optimum
        assert abs(0.5 * norms2[k, 0] - expected[k]) <= REL_TOL * expected[k] + ABS_TOL
    assert (guess != FREE).any()


def test_a_bound_released_by_the_optimum_is_freed() -> None:
    # One feasible level of three rows on six variables, with targets large against the
    # rows: only the Tikhonov term ε‖x‖² decides where x_0 goes. A guess that keeps x_0 at
    # its lower bound has a bound multiplier of the size of ε, far below the size of the
    # targets: the check must still see its sign, free x_0 and find the minimum-norm
    # optimum, as DAQP does.
    rng = np.random.default_rng(0)
    n = 6
    A = rng.standard_normal((3, n))
    levels = [{"A": A, "b": 1e4 * rng.standard_normal(3), "C": None, "l": None, "u": None}]
    lo, hi = -1e6 * np.ones(n), 1e6 * np.ones(n)
    lo[0] = -1.0
    fresh = HierarchicalSolver(n).solve([Level("L0", eq_matrix=A, eq_target=levels[0]["b"])],
                                        lo, hi)
    assert fresh.x[0] > 100.0  # the optimum has x_0 well inside its range
    rows, targets, offsets = _stack(levels)
    guess = np.zeros((1, n), dtype=np.int8)
    guess[0, 0] = AT_LOWER
    x_levels, norms2 = np.empty((1, n)), np.empty((1, 2))
    done = certify_equality_cascade(
        rows, targets, offsets, 1e-9, 1e-9, lo, hi, guess, x_levels, norms2
    )
    assert done == 1
    assert guess[0, 0] == FREE
    np.testing.assert_allclose(x_levels[0], fresh.x, rtol=1e-6)


def test_a_guess_on_an_infinite_bound_gives_up() -> None:
    rng = np.random.default_rng(4)
    levels, lo, hi = _equality_hierarchy(rng)
    hi[0] = np.inf
    rows, targets, offsets = _stack(levels)
    guess = np.zeros((3, N), dtype=np.int8)
    guess[0, 0] = AT_UPPER
    x_levels, norms2 = np.empty((3, N)), np.empty((3, 2))
    assert certify_equality_cascade(
        rows, targets, offsets, 1e-9, 1e-9, lo, hi, guess, x_levels, norms2
    ) == 0


def test_dependent_held_rows_are_dropped_and_still_hold() -> None:
    # Level 2 repeats level 1's rows (scaled): held, they are linearly dependent.
    rng = np.random.default_rng(8)
    n = 8
    A = rng.standard_normal((3, n))
    levels = [
        {"A": A, "b": rng.standard_normal(3), "C": None, "l": None, "u": None},
        {"A": 2.0 * A, "b": rng.standard_normal(3), "C": None, "l": None, "u": None},
        {"A": np.eye(n), "b": rng.standard_normal(n), "C": None, "l": None, "u": None},
    ]
    lo, hi = -10.0 * np.ones(n), 10.0 * np.ones(n)
    rows, targets, offsets = _stack(levels)
    guess = np.zeros((3, n), dtype=np.int8)
    x_levels, norms2 = np.empty((3, n)), np.empty((3, 2))
    assert certify_equality_cascade(
        rows, targets, offsets, 1e-9, 1e-9, lo, hi, guess, x_levels, norms2
    ) == 3
    expected = reference_cascade(levels, lo, hi)
    assert np.allclose(_values(levels, x_levels[2]), expected, rtol=REL_TOL, atol=ABS_TOL)

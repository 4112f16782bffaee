"""Tests of vendemmia.hqp.Level: construction, conversion and validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.hqp import Level

N = 5


def _error(**kwargs) -> InputError:
    with pytest.raises(InputError) as info:
        Level("admittance", **kwargs)
    return info.value


def test_equality_level_converts_to_float_arrays() -> None:
    level = Level("task", [[1, 0, 0, 0, 0], [0, 1, 0, 0, 0]], [1, 2])
    assert level.eq_matrix.dtype == np.float64 and level.eq_target.dtype == np.float64
    assert (level.n, level.n_eq, level.n_ineq, level.n_rows) == (N, 2, 0, 2)
    assert level.ineq_matrix is None and level.ineq_lower is None


def test_float64_arrays_are_kept_without_copy() -> None:
    A = np.eye(N)
    b = np.zeros(N)
    level = Level("task", A, b)
    assert level.eq_matrix is A and level.eq_target is b


def test_inequality_level_fills_missing_side_with_infinity() -> None:
    level = Level("limit", ineq_matrix=np.eye(N)[:2], ineq_upper=[1.0, 2.0])
    np.testing.assert_array_equal(level.ineq_lower, [-np.inf, -np.inf])
    level = Level("limit", ineq_matrix=np.eye(N)[:2], ineq_lower=[1.0, 2.0])
    np.testing.assert_array_equal(level.ineq_upper, [np.inf, np.inf])
    assert (level.n_eq, level.n_ineq, level.n_rows) == (0, 2, 2)


def test_mixed_level_and_infinite_bounds() -> None:
    level = Level(
        "mixed",
        eq_matrix=np.ones((1, N)),
        eq_target=[0.5],
        ineq_matrix=np.eye(N)[:3],
        ineq_lower=[-np.inf, 0.0, 1.0],
        ineq_upper=[1.0, np.inf, 1.0],  # lower == upper is allowed
    )
    assert (level.n_eq, level.n_ineq, level.n) == (1, 3, N)


def test_zero_row_blocks_count_as_absent() -> None:
    level = Level(
        "task", np.zeros((0, N)), np.zeros(0), ineq_matrix=np.eye(N)[:1], ineq_upper=[1.0]
    )
    assert level.eq_matrix is None and level.n_eq == 0 and level.n == N


def test_level_is_frozen() -> None:
    level = Level("task", np.eye(N), np.zeros(N))
    with pytest.raises(dataclasses.FrozenInstanceError):
        level.name = "other"  # type: ignore[misc]


def test_slack_helper() -> None:
    level = Level(
        "mixed",
        eq_matrix=np.eye(N)[:1],
        eq_target=[1.0],
        ineq_matrix=np.eye(N)[1:2],
        ineq_upper=[-1.0],
    )
    eq, ineq = level.slack(np.zeros(N))
    assert eq == pytest.approx(1.0) and ineq == pytest.approx(1.0)


def test_nan_target_message_names_level_and_field() -> None:
    error = _error(eq_matrix=np.eye(N), eq_target=[0.0, np.nan, 0.0, 0.0, 0.0])
    assert error.field == "level 'admittance'.eq_target"
    assert str(error) == "level 'admittance'.eq_target: contains NaN"


def test_non_finite_matrices_are_rejected() -> None:
    A = np.eye(N)
    A[1, 2] = np.inf
    error = _error(eq_matrix=A, eq_target=np.zeros(N))
    assert error.field == "level 'admittance'.eq_matrix" and "Inf" in str(error)
    C = np.eye(N)
    C[0, 0] = np.nan
    error = _error(ineq_matrix=C, ineq_upper=np.ones(N))
    assert error.field == "level 'admittance'.ineq_matrix" and "NaN" in str(error)


def test_shape_errors_name_the_field() -> None:
    assert _error(eq_matrix=np.ones(N), eq_target=[1.0]).field == "level 'admittance'.eq_matrix"
    assert (
        _error(eq_matrix=np.eye(N), eq_target=np.zeros(N - 1)).field
        == "level 'admittance'.eq_target"
    )
    assert (
        _error(eq_matrix=np.eye(N), eq_target=np.zeros((N, 1))).field
        == "level 'admittance'.eq_target"
    )
    assert (
        _error(ineq_matrix=np.eye(N), ineq_lower=np.zeros(3)).field
        == "level 'admittance'.ineq_lower"
    )
    error = _error(
        eq_matrix=np.eye(N),
        eq_target=np.zeros(N),
        ineq_matrix=np.eye(N + 1),
        ineq_upper=np.ones(N + 1),
    )
    assert error.field == "level 'admittance'.ineq_matrix" and "columns" in str(error)
    assert _error(eq_matrix=[["a"] * N], eq_target=[0.0]).field == "level 'admittance'.eq_matrix"


def test_missing_partners_name_the_field() -> None:
    assert _error(eq_matrix=np.eye(N)).field == "level 'admittance'.eq_target"
    assert _error(eq_target=np.zeros(N)).field == "level 'admittance'.eq_matrix"
    assert _error(ineq_matrix=np.eye(N)).field == "level 'admittance'.ineq_lower"
    assert _error(ineq_upper=np.ones(N)).field == "level 'admittance'.ineq_matrix"


def test_bound_errors_name_the_field() -> None:
    error = _error(ineq_matrix=np.eye(N)[:2], ineq_lower=[0.0, 2.0], ineq_upper=[1.0, 1.0])
    assert error.field == "level 'admittance'.ineq_lower" and "row 1" in str(error)
    error = _error(ineq_matrix=np.eye(N)[:2], ineq_lower=[0.0, 0.0], ineq_upper=[np.nan, 1.0])
    assert error.field == "level 'admittance'.ineq_upper" and "NaN" in str(error)
    error = _error(ineq_matrix=np.eye(N)[:1], ineq_lower=[np.inf], ineq_upper=[np.inf])
    assert error.field == "level 'admittance'.ineq_lower"
    error = _error(ineq_matrix=np.eye(N)[:1], ineq_lower=[-np.inf], ineq_upper=[-np.inf])
    assert error.field == "level 'admittance'.ineq_upper"


def test_a_level_needs_rows_and_a_name() -> None:
    assert _error().field == "level 'admittance'"
    assert _error(eq_matrix=np.zeros((0, N)), eq_target=np.zeros(0)).field == "level 'admittance'"
    with pytest.raises(InputError) as info:
        Level(3, np.eye(N), np.zeros(N))  # type: ignore[arg-type]
    assert info.value.field == "level.name"

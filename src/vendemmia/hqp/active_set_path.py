"""The active-set check's path through the solver: an all-equality hierarchy whose active
sets have not changed since the last solve needs no QP (:mod:`vendemmia.hqp.active_set`).

:class:`ActiveSetPath` holds it as methods of :class:`~vendemmia.hqp.HierarchicalSolver`:
:meth:`~ActiveSetPath.solve_stacked` for a caller that stacks the levels' rows itself (a
control tick), the check of Level objects, and the buffers (:class:`CheckBuffers`) for a
caller that runs the compiled check in its own compiled code. The remembered active sets
(``_guess``, one row of {−1, 0, 1} per level), the per-level solutions and norms are the
solver's.
"""

from __future__ import annotations

from collections.abc import Sequence
from time import perf_counter
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from vendemmia.hqp.active_set import (
    clamp_and_certify,
)
from vendemmia.hqp.level import Level
from vendemmia.hqp.result import HqpResult
from vendemmia.validation import FloatArray, is_plain_float_array

__all__ = ["ActiveSetPath", "CheckBuffers"]


def _is_vector(value: object, n: int) -> bool:
    """A C-contiguous, writeable float64 (n,) array already: the kind the compiled check has
    a version for (the hot path skips the conversion)."""
    return is_plain_float_array(value) and value.shape == (n,)  # type: ignore[union-attr]


class CheckBuffers(NamedTuple):
    """The solver's arrays for the active-set check (see :meth:`HierarchicalSolver.
    check_buffers`): the clamped box, the guesses and solutions per level and the level
    norms (the check's ε and δ are the solver's ``regularization`` and ``hold_tolerance``)."""

    box_lower: FloatArray
    box_upper: FloatArray
    guess: np.ndarray
    x_levels: FloatArray
    norms2: FloatArray


class ActiveSetPath:
    """The path of the module docstring, as methods of the solver (they read its ``n``,
    tolerances, remembered active sets and bound vectors, and call its box checks and its
    cascade when the check does not settle a solve)."""

    n: int
    regularization: float
    hold_tolerance: float
    slack_tolerance: float
    _guess: np.ndarray
    _offsets: np.ndarray
    _x_levels: FloatArray
    _norms2: FloatArray
    _check: CheckBuffers | None
    _bl: FloatArray
    _bu: FloatArray
    _stacked_rows: FloatArray
    _stacked_targets: FloatArray

    def _box(self, field: str, value: ArrayLike) -> FloatArray:
        raise NotImplementedError

    @staticmethod
    def _reject_box(lo: FloatArray, hi: FloatArray) -> None:
        raise NotImplementedError

    def _solve(self, levels: Sequence[Level], lo: FloatArray, hi: FloatArray,
               certify: bool) -> HqpResult:
        raise NotImplementedError

    def solve_stacked(
        self,
        rows: FloatArray,
        targets: FloatArray,
        offsets: np.ndarray,
        names: Sequence[str],
        lower: FloatArray,
        upper: FloatArray,
        *,
        check: bool = True,
    ) -> HqpResult:
        """Solve an all-equality hierarchy given as stacked rows, for a caller that built
        them itself (a control tick): level ``i`` is ``rows[offsets[i]:offsets[i + 1]] x =
        targets[...]``, called ``names[i]``; ``offsets`` is an int64 array of h + 1 entries.

        The arrays must be finite float64 with ``n`` columns, the box as in :meth:`solve`
        (it is checked). The same solution as :meth:`solve` on the same levels; the levels
        are built (and validated) only when the active-set check does not settle it;
        ``check=False`` skips the check (the caller ran it, see :meth:`check_buffers`).
        """
        n = self.n
        lo = lower if _is_vector(lower, n) else self._box("lower", lower)
        hi = upper if _is_vector(upper, n) else self._box("upper", upper)
        h = len(names)
        if check and self._guess.shape[0] == h:
            result = self._certify(rows, targets, offsets, names, lo, hi)
            if result is not None:
                return result
        levels = [
            Level(name, eq_matrix=rows[a:b], eq_target=targets[a:b])
            for name, a, b in zip(names, offsets[:-1].tolist(), offsets[1:].tolist(), strict=True)
        ]
        return self._solve(levels, lo, hi, False)

    def _certify_levels(
        self, levels: Sequence[Level], box_lo: FloatArray, box_hi: FloatArray
    ) -> HqpResult | None:
        """:meth:`_certify` for Level objects (stacked into the solver's buffers)."""
        h = len(levels)
        if self._guess.shape[0] != h:
            return None
        rows = self._stacked_rows
        targets = self._stacked_targets
        if self._offsets.shape[0] != h + 1:
            self._offsets = np.zeros(h + 1, dtype=np.int64)
        offsets = self._offsets
        m = 0
        for index, level in enumerate(levels):
            m_e = level._m_eq
            rows[m : m + m_e] = level.eq_matrix
            targets[m : m + m_e] = level.eq_target
            m += m_e
            offsets[index + 1] = m
        names = [level.name for level in levels]
        return self._certify(rows[:m], targets[:m], offsets, names, box_lo, box_hi)

    def _certify(
        self,
        rows: FloatArray,
        targets: FloatArray,
        offsets: np.ndarray,
        names: Sequence[str],
        box_lo: FloatArray,
        box_hi: FloatArray,
    ) -> HqpResult | None:
        """The solution of an all-equality hierarchy if the active sets of the last solve
        still hold at every level (checked exactly, see :mod:`vendemmia.hqp.active_set`),
        else None. The box (infinities allowed) is checked and clamped here."""
        h = len(names)
        if self._guess.shape[0] != h:
            return None
        buffers = self.check_buffers(h)
        start = perf_counter()
        done = clamp_and_certify(
            box_lo, box_hi, buffers.box_lower, buffers.box_upper, rows, targets, offsets,
            self.regularization, self.hold_tolerance, buffers.guess, buffers.x_levels,
            buffers.norms2,
        )
        elapsed = (perf_counter() - start) / h
        if done < 0:
            self._reject_box(box_lo, box_hi)
        if done < h:
            return None
        return self.certified_result(names, elapsed)

    def check_buffers(self, h: int) -> CheckBuffers:
        """The arrays of the active-set check for a hierarchy of ``h`` levels, for a caller
        that runs :func:`~vendemmia.hqp.active_set.clamp_and_certify` in its own compiled
        code (a control tick) and then calls :meth:`certified_result` or, when the check did
        not settle it, :meth:`solve_stacked` with ``check=False``."""
        buffers = self._check
        if (
            buffers is not None
            and buffers.guess is self._guess
            and buffers.x_levels.shape[0] == h
            and buffers.box_lower.base is self._bl
        ):
            return buffers
        n = self.n
        if self._guess.shape[0] != h:
            self._guess = np.zeros((h, n), dtype=np.int8)
        if self._x_levels.shape[0] != h:
            self._x_levels = np.empty((h, n))
            self._norms2 = np.empty((h, 2))
        self._check = CheckBuffers(self._bl[:n], self._bu[:n], self._guess, self._x_levels,
                                   self._norms2)
        return self._check

    def has_guess(self, h: int) -> bool:
        """Whether the solver holds active sets of a hierarchy of ``h`` levels from an
        earlier solve (else :meth:`solve` goes straight to the DAQP cascade)."""
        return self._guess.shape[0] == h

    def certified_result(self, names: Sequence[str], solve_time_s: float) -> HqpResult:
        """The result of a hierarchy the active-set check settled (in :meth:`check_buffers`),
        each level reporting ``solve_time_s`` and no QP iterations."""
        return HqpResult.from_norms(self._x_levels[len(names) - 1].copy(), names,
                                    self._norms2.tolist(), self.slack_tolerance, solve_time_s)

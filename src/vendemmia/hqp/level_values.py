"""What a level's rows give at a point, and whether a solution of a level can be accepted.

Pure functions on a :class:`~vendemmia.hqp.Level` and a point ``x`` (no solver state): the
slack ``w = [A x − b; clip(C x, l, u) − C x]``, its squared norm (the value a level
minimises, Eq. 4) and the size of the rows' values; the level equilibrated (each row
divided by its norm) and whether it leaves no slack; and the acceptance test of a level's
solution: finite, clipped into the box, every held row of the levels above inside its band.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from vendemmia.hqp.level import Level
from vendemmia.validation import FloatArray

__all__ = [
    "DAQP_OPTIMAL",
    "Accepted",
    "LevelSolution",
    "Slack",
    "accept_solution",
    "daqp_reason",
    "equilibrated",
    "inverse_row_norms",
    "leaves_no_slack",
    "level_size",
    "level_slack",
    "level_value",
    "row_norms",
]

#: DAQP's exit flag of an optimal solution (any other is a failure here).
DAQP_OPTIMAL = 1
_DAQP_FLAGS = {
    -1: "declared the level infeasible",
    -2: "cycled",
    -3: "found the level unbounded",
    -4: "stopped at its iteration limit",
    -5: "found the Hessian not positive definite",
    -6: "found the initial active set overdetermined",
}
# How far (relative to its value) a held row may end up beyond its band before a level's
# solution is refused: 10δ, room for DAQP's tolerance in its own scaling and for the clip
# into the box.
_HOLD_SLIP = 1e-8
# A level whose row norms spread over more than this factor is solved equilibrated first
# (see vendemmia.hqp.solver).
_SCALE_SPREAD = 100.0
# A row shorter than this, relative to the longest of its level, counts as zero.
_NULL_ROW = 1e-9


class Slack(NamedTuple):
    """What a level's rows give at a point (:func:`level_slack`): ``A x``, ``‖A x − b‖²``,
    the inequality slack ``w`` and ``‖w‖²`` (None and 0 where the level has no such rows)."""

    ax: FloatArray | None
    eq2: float
    w: FloatArray | None
    in2: float

    @property
    def value(self) -> float:
        """``‖A x − b‖² + ‖w‖²``: what the level minimises (Eq. 4)."""
        return self.eq2 + self.in2


class Accepted(NamedTuple):
    """A solution of a level that :func:`accept_solution` accepted, and its slack there."""

    x: FloatArray
    slack: Slack


class LevelSolution(NamedTuple):
    """One level's QP: its accepted solution (None when every attempt failed), the solver's
    iterations, the multipliers of its last DAQP solve (None after a fallback) and why it
    failed (empty when it did not)."""

    accepted: Accepted | None
    iterations: int
    lam: FloatArray | None
    reason: str


def daqp_reason(flag: int) -> str:
    """What a DAQP exit flag means (for a level report's reason)."""
    if flag == DAQP_OPTIMAL:
        return "its solution broke a hold of a higher level or was not finite"
    return _DAQP_FLAGS.get(flag, f"exit flag {flag}")


def accept_solution(x: FloatArray, level: Level, held_rows: FloatArray, lower: FloatArray,
                    upper: FloatArray, box: tuple[FloatArray, FloatArray]) -> Accepted | None:
    """``x`` clipped into the box, with the level's slack there, if it is finite and keeps
    every held row inside its band (``lower``/``upper`` after the box's ``n`` entries, with
    a slip of ``_HOLD_SLIP`` relative to the row's value), else None."""
    np.maximum(x, box[0], out=x)
    np.minimum(x, box[1], out=x)
    slack = level_slack(level, x)
    if not math.isfinite(slack.value):
        return None
    k = held_rows.shape[0]
    if k:
        n = x.shape[0]
        values = held_rows @ x
        slip = _HOLD_SLIP * (1.0 + np.abs(values))
        if not (np.all(values >= lower[n : n + k] - slip)
                and np.all(values <= upper[n : n + k] + slip)):
            return None
    return Accepted(x, slack)


def _squared_row_norms(matrix: FloatArray) -> FloatArray:
    return np.square(matrix) @ np.ones(matrix.shape[1])


def row_norms(matrix: FloatArray) -> FloatArray:
    """The Euclidean norm of every row of ``matrix`` (with :func:`inverse_row_norms`, the
    one place hqp computes them)."""
    return np.sqrt(_squared_row_norms(matrix))


def inverse_row_norms(matrix: FloatArray) -> FloatArray:
    """1/‖row‖ for every row of ``matrix``; a zero row (squared norm below 1e-300) gets
    1e150, so that it stays zero when scaled."""
    return np.maximum(_squared_row_norms(matrix), 1e-300) ** -0.5


def equilibrated(level: Level) -> Level | None:
    """``level`` with every row divided by its Euclidean norm (targets and bounds too), or
    None when its rows' norms lie within a factor ``_SCALE_SPREAD`` of each other. Rows
    shorter than ``_NULL_ROW`` times the longest (zero rows, and rows that are rounding
    noise: a Jacobian column of a joint that does not move the task) count as zero: they
    take no part in the spread and are left as they are."""
    norms = [row_norms(m) for m in (level.eq_matrix, level.ineq_matrix) if m is not None]
    every = np.concatenate(norms)
    largest = float(every.max())
    meaningful = every[every > _NULL_ROW * largest]
    if meaningful.size == 0 or largest <= _SCALE_SPREAD * float(meaningful.min()):
        return None
    kwargs = {}
    if level.eq_matrix is not None:
        inv = _inverse_norms(norms[0], largest)
        kwargs["eq_matrix"] = level.eq_matrix * inv[:, None]
        kwargs["eq_target"] = level.eq_target * inv
    if level.ineq_matrix is not None:
        inv = _inverse_norms(norms[-1], largest)
        kwargs["ineq_matrix"] = level.ineq_matrix * inv[:, None]
        kwargs["ineq_lower"] = level.ineq_lower * inv
        kwargs["ineq_upper"] = level.ineq_upper * inv
    return Level(level.name, **kwargs)


def _inverse_norms(norms: FloatArray, largest: float) -> FloatArray:
    """1/‖row‖, and 1 for the rows that count as zero (see :func:`equilibrated`)."""
    inv = np.ones_like(norms)
    meaningful = norms > _NULL_ROW * largest
    inv[meaningful] = 1.0 / norms[meaningful]
    return inv


def leaves_no_slack(scaled: Level, x: FloatArray, slack_tolerance: float) -> bool:
    """True when the equilibrated level ``scaled`` leaves no slack at ``x``: below
    ``slack_tolerance`` relative to its rows' values, as for the status of any level."""
    slack = math.sqrt(level_slack(scaled, x).value)
    return slack <= slack_tolerance or slack <= slack_tolerance * (1.0 + level_size(scaled, x))


def level_slack(level: Level, x: FloatArray) -> Slack:
    """``(A x, ‖A x − b‖², w, ‖w‖²)`` of ``level`` at ``x``, where ``w = clip(C x, l, u) −
    C x`` is the smallest inequality slack (``None`` and 0 where the level has no such
    rows)."""
    ax = w = None
    eq2 = in2 = 0.0
    Ae = level.eq_matrix
    if Ae is not None:
        ax = Ae @ x
        r = ax - level.eq_target
        eq2 = float(r @ r)
    C = level.ineq_matrix
    if C is not None:
        cx = C @ x
        w = np.minimum(np.maximum(cx, level.ineq_lower), level.ineq_upper)
        w -= cx
        in2 = float(w @ w)
    return Slack(ax, eq2, w, in2)


def level_value(level: Level, x: FloatArray) -> float:
    """``‖w‖²`` of ``level`` at ``x``: the squared slack norm the level minimises."""
    return level_slack(level, x).value


def level_size(level: Level, x: FloatArray) -> float:
    """``‖[A x; C x]‖``: the scale of the values of the rows of ``level`` at ``x``."""
    size2 = 0.0
    if level.eq_matrix is not None:
        ax = level.eq_matrix @ x
        size2 += float(ax @ ax)
    if level.ineq_matrix is not None:
        cx = level.ineq_matrix @ x
        size2 += float(cx @ cx)
    return math.sqrt(size2)

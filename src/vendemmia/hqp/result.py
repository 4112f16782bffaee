"""What a hierarchical solve returns: the solution and one report per level (paper Eq. 4).

For level ``i`` the report gives the slack that level had to accept at its own stage of the
cascade, ``‖w_i‖ = sqrt(‖A_i x_i − b_i‖² + ‖clip(C_i x_i, l_i, u_i) − C_i x_i‖²)``, evaluated
at the cascade iterate ``x_i`` just after level ``i`` was solved. Lower levels keep that slack
(up to the solver's hold tolerance), so the final ``x`` shows the same values.

The types are immutable and cheap to build at every control tick: ``LevelReport`` is a
``NamedTuple``; an ``HqpResult`` of a tick the active-set check settled makes its reports on
first access, from the level norms it keeps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import Enum
from typing import NamedTuple

from vendemmia.validation import FloatArray

__all__ = ["HqpResult", "LevelReport", "LevelStatus"]


class LevelStatus(Enum):
    """Outcome of one level of the cascade."""

    OPTIMAL = "optimal"
    """The level is satisfied: its slack is below the solver's (relative) slack tolerance."""
    RELAXED = "relaxed"
    """The level conflicts with higher levels or the box; its slack absorbed the conflict."""
    SOLVER_FAILED = "solver_failed"
    """The level's optimum was not reached (its report says why); the level was skipped
    and the previous solution kept."""


class LevelReport(NamedTuple):
    """Per-level diagnostics.

    Attributes:
        name: the level's name.
        status: see :class:`LevelStatus`.
        slack_norm: ``‖w_i‖`` over equality residuals and inequality slacks together.
        equality_residual_norm: ``‖A_i x_i − b_i‖`` (0 without equality rows).
        inequality_violation_norm: distance of ``C_i x_i`` to ``[l_i, u_i]`` (0 without
            inequality rows).
        iterations: active-set iterations the QP solver used (0 when the active-set check
            settled the level: no QP was solved).
        solve_time_s: wall-clock time of this level's QP update and solve, in seconds; for
            a level settled by the active-set check, its share of the check (of the whole
            compiled call, in a control tick).
        reason: why the level failed (which solver, how, and what its fallbacks did);
            empty for an optimal or relaxed level.
    """

    name: str
    status: LevelStatus
    slack_norm: float
    equality_residual_norm: float
    inequality_violation_norm: float
    iterations: int
    solve_time_s: float
    reason: str = ""


class HqpResult:
    """Solution of the cascade: ``x`` (always finite, inside the box) and the level reports,
    in priority order (immutable).

    Args:
        x: the solution.
        levels: the level reports.
    """

    __slots__ = ("_levels", "_norms", "x")

    x: FloatArray

    def __init__(self, x: FloatArray, levels: tuple[LevelReport, ...]) -> None:
        _set(self, "x", x)
        _set(self, "_levels", tuple(levels))
        _set(self, "_norms", None)

    @classmethod
    def from_norms(cls, x: FloatArray, names: Sequence[str], norms2: Sequence[Sequence[float]],
                   slack_tolerance: float, solve_time_s: float) -> HqpResult:
        """The result of a cascade whose levels were all solved exactly (no QP iterations):
        level ``i`` called ``names[i]`` with ``norms2[i] = (‖A_i x_i − b_i‖², ‖A_i x_i‖²)``,
        relaxed when its slack exceeds ``slack_tolerance`` (1 + ‖A_i x_i‖), each reporting
        ``solve_time_s``. The reports are made on first access."""
        result = _new(cls)
        _set(result, "x", x)
        _set(result, "_levels", None)
        _set(result, "_norms", (tuple(names), norms2, slack_tolerance, solve_time_s))
        return result

    @property
    def levels(self) -> tuple[LevelReport, ...]:
        """The level reports, in priority order."""
        levels = self._levels
        if levels is None:
            names, norms2, tol, solve_time_s = self._norms
            reports = []
            for name, (eq2, value2) in zip(names, norms2, strict=True):
                slack = math.sqrt(eq2)
                relaxed = slack > tol * (1.0 + math.sqrt(value2))
                reports.append(LevelReport(name, LevelStatus.RELAXED if relaxed
                                           else LevelStatus.OPTIMAL, slack, slack, 0.0, 0,
                                           solve_time_s))
            levels = tuple(reports)
            _set(self, "_levels", levels)
        return levels

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"an HqpResult is immutable (cannot set {name!r})")

    def __repr__(self) -> str:
        return f"HqpResult(x={self.x!r}, levels={self.levels!r})"

    @property
    def ok(self) -> bool:
        """True when no level's QP failed (relaxed levels are a normal outcome)."""
        return not self.failed_levels

    @property
    def failed_levels(self) -> tuple[str, ...]:
        """The names of the levels reported ``SOLVER_FAILED`` (none when every level was
        solved exactly: the reports are then not made to find out)."""
        if self._levels is None:
            return ()
        failed = LevelStatus.SOLVER_FAILED
        return tuple(report.name for report in self._levels if report.status is failed)

    def report(self, name: str) -> LevelReport:
        """Return the report of the level called ``name`` (the first one, if repeated)."""
        for level in self.levels:
            if level.name == name:
                return level
        raise KeyError(name)


_new = object.__new__
_set = object.__setattr__

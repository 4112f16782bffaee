"""Strict-priority hierarchical QP (HQP) solver: the cascade of paper Eq. 4 on DAQP.

Given levels ``1 … h`` (see :class:`vendemmia.hqp.Level`) and a hard box ``lo ≤ x ≤ hi`` that
ranks above every level, the ``i``-th QP of the cascade is::

    min_{x, w}  ½‖A_i x − b_i‖² + ½‖w‖² + ½ε‖x‖² + ½‖Â_e x − ĉ_e‖²
    s.t.        lo ≤ x ≤ hi                                   (simple bounds)
                l_i ≤ C_i x + w ≤ u_i                         (own inequality rows)
                ĉ_e − δ ≤ Â_e x ≤ ĉ_e + δ                     (held equality rows, k < i)
                (l_k − w*_k)/‖c_k‖ − δ ≤ ĉ_k x ≤ (u_k − w*_k)/‖c_k‖ + δ
                                                              (held inequality rows, k < i)

where ``x*_k`` is the solution found at level ``k``, ``w*_k = clip(C_k x*_k, l_k, u_k) −
C_k x*_k`` its optimal inequality slack, the hats mark rows divided by their Euclidean norm
(so that the hold tolerance ``δ`` means the same for every row whatever its scale) and
``ĉ_e = Â_e x*_k`` are the held values of the equality rows of the levels above.

* The equality slack is the residual ``A_i x − b_i`` itself, so it needs no variable;
  inequality rows get one explicit slack each: the variables are ``z = [x; w]``, of which
  only ``x`` is bounded. Equality and inequality slacks are weighed equally.
* The Tikhonov term ``ε`` makes the Hessian positive definite, as DAQP expects, and picks
  the minimum-norm solution among the optima (a level with large rows gets at least
  3e-11 times its mean curvature, lest ε drown in the rounding of ``AᵀA``).
* Since the optimal slack of a level is unique, holding it keeps that level's optimum: the
  result is lexicographically optimal, no lower level degrading a higher one (beyond ``δ``).
  A band of width ``2δ`` rather than an equality keeps the held rows consistent when a held
  level was infeasible and its rows are linearly dependent.
* The last cost term, the *stiffness* ``½‖Â_e x − ĉ_e‖²`` over the held equality rows (and
  the held inequality rows that cannot move either: violated ones, and ``l ≈ u``), does
  not move the solution (those rows can only move by ``δ``, which changes the term by at most
  ``½δ²`` per row) but it gives every held direction unit curvature. Without it DAQP, which
  works on the problem scaled by ``H^{-1/2}``, sees a band of width ``2δ`` along a direction
  the level's cost ignores (curvature ``ε``) as ``2δ√ε`` wide, below any sensible tolerance,
  and then declares feasible levels infeasible whenever held rows are linearly dependent.

The Hessian and the gradient come out of one matrix product with a preallocated augmented
matrix ``[√ε I, 0; A, −b; Â_e, −ĉ_e]``, whose Gram product is ``[H; fᵀ]``. Each level index
owns a persistent ``daqp.Model``, updated in place (and so warm-started from its previous
active set) while the level's dimensions are unchanged and set up again when they change.

Rows of very different scales in one level (norms spread over more than a factor of 100,
see :func:`~vendemmia.hqp.level_values.equilibrated`) make the level's QP ill-conditioned:
``ε`` relative to the mean curvature outweighs the small rows, and DAQP may stop at its
iteration limit. Such a level is first solved *equilibrated*, every row (and its target or
bounds) divided by its norm. A level that then leaves no slack has the same optimal set
whatever the rows' weights, so that is its optimum; its slack is reported in the caller's
units. Otherwise the level is infeasible and its optimum is that of the rows as given
(Eq. 4): it is solved so, the bias of a raised ``ε`` removed by proximal steps
(:meth:`HierarchicalSolver._refine`), and the exact null-space solve of
:mod:`vendemmia.hqp.null_space` replaces DAQP's answer when its slack is lower. The
controller turns this off (``equilibrate=False``): its rows are gains times Jacobians,
benign, and its ticks keep the cost they were measured with.

A solution is accepted only when DAQP's exit flag says optimal, it is finite and every held
row is inside its band (to 1e-8, relative; see
:func:`~vendemmia.hqp.level_values.accept_solution`): a lower level cannot degrade a higher
one. A level whose QP fails is solved again in fresh workspaces (see
:meth:`HierarchicalSolver._recover`), then exactly in the null space of its holds
(:meth:`HierarchicalSolver._null_space_qp`), and only then with looser holds; if that
fails too, the level is skipped: the
previous iterate is kept (for the first level, the origin clipped into the box), nothing of
the level is held, and its report says ``SOLVER_FAILED`` and why. The returned ``x`` is
always finite and in the box: every level's solution is clipped into it (DAQP honours
bounds to its tolerance in its own scaling only, which is loose in ``x`` along directions of
curvature ``ε``).

This module is the cascade itself: the loop over the levels and the solver's store of held
rows and bound vectors, whose invariant (the bounds of every level a prefix of the vectors,
its held rows a prefix of the store: views, not copies) is kept in one place. One level's QP
(its cost, constraints, DAQP call and the holds it leaves: :mod:`~vendemmia.hqp.level_qp`),
the fallbacks after a refused answer (:mod:`~vendemmia.hqp.fallbacks`), the path of the
active-set check (:mod:`~vendemmia.hqp.active_set_path`), a level's workspace
(:mod:`~vendemmia.hqp.workspace`) and its values (:mod:`~vendemmia.hqp.level_values`) live in
their own modules, the first three as methods of :class:`HierarchicalSolver`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from time import perf_counter

import daqp  # noqa: F401 (the QP library of the cascade, reachable as solver.daqp)
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import InputError
from vendemmia.hqp.active_set import (
    AT_LOWER,
    AT_UPPER,
    DAQP_INF,
    FREE,
    clamp_box,
)
from vendemmia.hqp.active_set_path import ActiveSetPath, CheckBuffers
from vendemmia.hqp.level import Level
from vendemmia.hqp.level_qp import LevelQp
from vendemmia.hqp.level_values import (
    Accepted,
    LevelSolution,
    Slack,
    equilibrated,
    leaves_no_slack,
    level_size,
    level_slack,
)
from vendemmia.hqp.result import HqpResult, LevelReport, LevelStatus
from vendemmia.hqp.workspace import Workspace
from vendemmia.validation import FloatArray, as_positive, real_array

__all__ = ["CheckBuffers", "HierarchicalSolver"]

_OPTIMAL = LevelStatus.OPTIMAL
_RELAXED = LevelStatus.RELAXED
_FAILED = LevelStatus.SOLVER_FAILED
# DAQP's proximal regularisation for the fallback (see HierarchicalSolver.__init__); DAQP
# raises it to 3e-6 times the largest curvature anyway.
_EPS_PROX = 1e-6
_STRONG_EPS_PROX = 1e-3  # the last resort


def _remember_active_set(state: np.ndarray, solution: LevelSolution, satisfied: bool,
                         box: tuple[FloatArray, FloatArray]) -> None:
    """Write into ``state`` which bounds a level's solution sits on (the next solve's guess
    for the active-set check): from DAQP's multipliers when it solved the level as given,
    else from where the solution lies; all free when it failed."""
    state[:] = FREE
    if solution.accepted is None:
        return
    if solution.lam is not None and not satisfied:
        np.sign(solution.lam[: state.shape[0]], out=state, casting="unsafe")
        return
    x = solution.accepted.x
    state[x >= box[1]] = AT_UPPER
    state[x <= box[0]] = AT_LOWER


def _report(level: Level, slack: Slack, status: LevelStatus, solution: LevelSolution,
            elapsed: float) -> LevelReport:
    """The report of a level solved (or failed, the previous iterate kept) with ``slack``."""
    return LevelReport(level.name, status, math.sqrt(slack.value), math.sqrt(slack.eq2),
                       math.sqrt(slack.in2), solution.iterations, elapsed, solution.reason)


class HierarchicalSolver(LevelQp, ActiveSetPath):
    """Cascade of strict-priority QPs (paper Eq. 4) solved with persistent DAQP workspaces.

    Args:
        n: size of the decision variable ``x`` (e.g. the number of joint velocities).
        regularization: Tikhonov weight ``ε`` on ``½‖x‖²`` in every level's cost, > 0; a
            level with large rows gets at least 3e-11 times its mean curvature ``‖A‖²_F/n``
            (below that, ε would drown in the rounding of ``AᵀA``).
        hold_tolerance: ``δ``, how far a held (normalised) row of a higher level may move.
        primal_tolerance: DAQP's ``primal_tol``, which it applies to its internally scaled
            constraints (rows of ``A H^{-1/2}``, normalised). Thanks to the stiffness term a
            held row is not stretched by that scaling, so a tolerance far below ``δ`` (the
            default 1e-12 against ``δ = 1e-9``) keeps the holds to their bands. A bound along
            a direction of curvature ``ε`` is stretched by ``1/√ε`` and, with rounding, may
            be off by up to ~1e-5 in ``x``: every level's solution is clipped into the box.
        slack_tolerance: a level whose slack norm exceeds this, relative to the size of its
            rows' values (``‖w‖ > tol·(1 + ‖[A x; C x]‖)``), is reported ``RELAXED``; below,
            the slack is solver noise (DAQP resolves a residual to ~1e-8 of the targets).
        iteration_limit: DAQP's ``iter_limit`` for each level (a level that cycles costs
            that many iterations before its fallbacks are tried).
        equilibrate: solve the levels whose row norms spread over more than a factor of 100
            equilibrated first (module docstring). A caller whose rows are known to be
            benign (gains times Jacobians, say) may turn it off: a spread level then costs
            one QP, not up to two and an exact solve.

    The solver is generic: it knows nothing about robots. It is not thread-safe, since its
    workspaces are reused (and warm-started) from one call to the next.
    """

    def __init__(
        self,
        n: int,
        *,
        regularization: float = 1e-9,
        hold_tolerance: float = 1e-9,
        primal_tolerance: float = 1e-12,
        slack_tolerance: float = 1e-6,
        iteration_limit: int = 1000,
        equilibrate: bool = True,
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise InputError("n", f"must be a positive integer, got {n!r}")
        if isinstance(iteration_limit, bool) or not isinstance(iteration_limit, int):
            raise InputError("iteration_limit", f"must be an integer, got {iteration_limit!r}")
        if iteration_limit < 1:
            raise InputError("iteration_limit", f"must be >= 1, got {iteration_limit}")
        self.n = int(n)
        self.regularization = as_positive("regularization", regularization)
        self.hold_tolerance = as_positive("hold_tolerance", hold_tolerance)
        self.primal_tolerance = as_positive("primal_tolerance", primal_tolerance)
        self.slack_tolerance = as_positive("slack_tolerance", slack_tolerance)
        if not isinstance(equilibrate, bool):
            raise InputError("equilibrate", f"must be a bool, got {equilibrate!r}")
        self.equilibrate = equilibrate
        self._delta = self.hold_tolerance
        self._settings = {"primal_tol": self.primal_tolerance, "iter_limit": iteration_limit}
        # DAQP's proximal mode solves a sequence of problems regularised by eps_prox, each
        # centred on the previous solution, converging to the minimiser of the given one:
        # better conditioned subproblems, so sturdier on degenerate levels, but less
        # accurate (a residual ~1e-6 where the plain mode leaves ~1e-9): a fallback only.
        self._proximal_settings = {**self._settings, "eps_prox": _EPS_PROX}
        self._strong_proximal_settings = {**self._settings, "eps_prox": _STRONG_EPS_PROX}
        self._workspaces: list[Workspace] = []
        self._grow(4 * self.n)
        # The active sets of the last all-equality solve, per level (see _certify).
        self._guess = np.zeros((0, self.n), dtype=np.int8)
        self._offsets = np.zeros(1, dtype=np.int64)
        self._x_levels = np.empty((0, self.n))
        self._norms2 = np.empty((0, 2))
        self._check: CheckBuffers | None = None

    def _grow(self, rows: int) -> None:
        """Size the store of held rows for ``rows`` rows. The bound vectors start with the
        box, then hold one entry per held row, so the bounds of every level are a prefix of
        them and its held rows a prefix of ``_held``: views, not copies."""
        self._capacity = rows
        self._held = np.empty((rows, self.n))  # held rows, normalised
        self._stiff = np.empty((rows, self.n))  # the stiff ones among them
        self._neg_centre = np.empty(rows)  # -â x* of each stiff row
        self._bl = np.empty(self.n + rows)
        self._bu = np.empty(self.n + rows)
        self._stacked_rows = np.empty((rows, self.n))
        self._stacked_targets = np.empty(rows)

    def reset(self, free_guess_levels: int = 0) -> None:
        """Drop every DAQP workspace and the remembered active sets: the next solve starts
        from scratch (no warm start). With ``free_guess_levels`` = h > 0, the next solve of
        an all-equality hierarchy of h levels first checks the guess that no variable sits
        on a bound (exact when it holds; the DAQP cascade otherwise)."""
        self._workspaces.clear()
        self._guess = np.zeros((free_guess_levels, self.n), dtype=np.int8)

    def solve(self, levels: Sequence[Level], lower: ArrayLike, upper: ArrayLike) -> HqpResult:
        """Solve the hierarchy ``levels`` (highest priority first) under ``lower ≤ x ≤ upper``.

        Args:
            levels: the priority levels, each with ``n`` columns.
            lower: box lower bounds, shape ``(n,)``; ``-inf`` allowed.
            upper: box upper bounds, shape ``(n,)``; ``+inf`` allowed; ``lower ≤ upper``.

        Returns:
            The finite solution ``x``, inside the box, and one :class:`LevelReport` per level.

        Raises:
            InputError: on malformed input, naming the field.
        """
        return self._solve(levels, self._box("lower", lower), self._box("upper", upper), True)

    def _solve(
        self, levels: Sequence[Level], lo: FloatArray, hi: FloatArray, certify: bool
    ) -> HqpResult:
        """:meth:`solve` on a checked box; ``certify=False`` skips the active-set check (the
        caller has just tried it)."""
        n = self.n
        self._check_levels(levels)
        # While no inequality row is held, the held rows are the stiff rows: share the store.
        shared = not any(level._m_ineq for level in levels[:-1])
        stiff = self._held if shared else self._stiff
        # Copy the box in front of the bound vectors, infinities as DAQP's ±1e30.
        box = (self._bl[:n], self._bu[:n])
        if not clamp_box(lo, hi, *box):
            self._reject_box(lo, hi)
        # An all-equality hierarchy whose active sets have not changed since the last solve
        # needs no QP: check them exactly (see vendemmia.hqp.active_set).
        equality_only = shared and not levels[-1]._m_ineq if levels else False
        if equality_only:
            certified = self._certify_levels(levels, *box) if certify else None
            if certified is not None:
                return certified
            if self._guess.shape[0] != len(levels):
                self._guess = np.zeros((len(levels), n), dtype=np.int8)
        while len(self._workspaces) < 2 * len(levels):  # per level: as given, equilibrated
            self._workspaces.append(Workspace())

        k = k_s = 0  # rows held so far, of which stiff (held rows that cannot move)
        x = None  # the current iterate; None stands for the origin clipped into the box
        reports = []
        # Bound ranges of the held rows of relaxed levels: only those are ever widened (see
        # _recover), so a satisfied level above stays held to δ.
        widenable: list[slice] = []
        for index, level in enumerate(levels):
            start = perf_counter()
            stores = (self._held, stiff, self._neg_centre, k, k_s)
            solution, satisfied = self._solve_level(index, level, stores, x, box, widenable)
            if equality_only:  # which bounds the solution sits on, for the next solve
                _remember_active_set(self._guess[index], solution, satisfied, box)
            elapsed = perf_counter() - start
            accepted = solution.accepted
            if accepted is None:
                x = np.minimum(np.maximum(0.0, box[0]), box[1]) if x is None else x
                reports.append(_report(level, level_slack(level, x), _FAILED, solution,
                                       elapsed))
                continue
            x, slack = accepted
            # Relaxed when the slack exceeds the tolerance relative to the rows' values
            # (computed only when the absolute test does not settle it); an equilibrated
            # level that left no slack was settled by the same test on its normalised rows.
            norm, tol = math.sqrt(slack.value), self.slack_tolerance
            relaxed = not satisfied and norm > tol and norm > tol * (1.0 + level_size(level, x))
            if index != len(levels) - 1:  # hold the level for the levels below it
                k, k_s = self._hold(level, x, slack, stores, relaxed, widenable)
            reports.append(_report(level, slack, _RELAXED if relaxed else _OPTIMAL, solution,
                                   elapsed))
        if x is None:  # no levels at all
            x = np.minimum(np.maximum(0.0, box[0]), box[1])
        return HqpResult(x, tuple(reports))

    def _check_levels(self, levels: Sequence[Level]) -> None:
        """Raise InputError unless every level is a Level with ``n`` columns; grow the held
        rows' store to fit them all."""
        total_rows = 0
        for index, level in enumerate(levels):
            if not isinstance(level, Level):
                kind = type(level).__name__
                raise InputError(f"levels[{index}]", f"expected a Level, got {kind}")
            if level._n != self.n:
                raise InputError(f"level {level.name!r}",
                                 f"has {level._n} columns but the solver has n={self.n}")
            total_rows += level._m_eq + level._m_ineq
        if total_rows > self._capacity:
            self._grow(total_rows)

    def _solve_level(self, index: int, level: Level, stores: tuple, x: FloatArray | None,
                     box: tuple[FloatArray, FloatArray], widenable: list[slice],
                     ) -> tuple[LevelSolution, bool]:
        """Level ``index`` of the cascade: its solution, and whether it is the equilibrated
        level's, which left no slack. A level whose rows differ widely in scale is first
        solved equilibrated (each row divided by its norm): if that leaves no slack, it is
        the level's optimum whatever the weights (Eq. 4 included); otherwise the level is
        infeasible and its optimum is the one of the rows as given."""
        workspaces = self._workspaces
        scaled = equilibrated(level) if self.equilibrate else None
        first_pass = None
        if scaled is not None:
            first_pass = self._level_qp(workspaces[2 * index + 1], scaled, stores, x, box,
                                        widenable)
            accepted = first_pass.accepted
            if accepted is not None and leaves_no_slack(scaled, accepted.x,
                                                        self.slack_tolerance):
                # Its slack in the caller's units, for the report and the holds.
                return first_pass._replace(accepted=Accepted(
                    accepted.x, level_slack(level, accepted.x))), True
        solution = self._level_qp(workspaces[2 * index], level, stores, x, box, widenable,
                                  refine=scaled is not None)
        if solution.accepted is None and first_pass is not None and first_pass.accepted is None:
            solution = first_pass._replace(
                reason=f"{solution.reason}; equilibrated: {first_pass.reason}")
        return solution, False

    def _box(self, field: str, value: ArrayLike) -> FloatArray:
        box = real_array(field, value)  # real numbers only: no booleans, no complex
        if box.shape != (self.n,):
            raise InputError(field, f"expected shape ({self.n},), got {box.shape}")
        if not (box.flags.c_contiguous and box.flags.writeable):
            box = box.copy()  # the kind of array the compiled check has a version for
        return box

    @staticmethod
    def _reject_box(lo: FloatArray, hi: FloatArray) -> None:
        """Raise the InputError that explains why the box is unusable."""
        for field, box in (("lower", lo), ("upper", hi)):
            if np.isnan(box).any():
                j = int(np.flatnonzero(np.isnan(box))[0])
                raise InputError(field, f"contains NaN at index {j}")
        crossed = np.flatnonzero(~(lo <= hi))
        if crossed.size:
            j = int(crossed[0])
            raise InputError("lower", f"exceeds upper at index {j}: {lo[j]!r} > {hi[j]!r}")
        if (lo >= DAQP_INF).any():
            j = int(np.flatnonzero(lo >= DAQP_INF)[0])
            raise InputError("lower", f"is +inf (or beyond 1e30) at index {j}")
        j = int(np.flatnonzero(hi <= -DAQP_INF)[0])
        raise InputError("upper", f"is -inf (or beyond -1e30) at index {j}")

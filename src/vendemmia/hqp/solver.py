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

This module is the cascade itself (≈ 700 lines with this docstring): the loop over the
levels, one level's QP (its cost, constraints and DAQP call), the holds it leaves for the
levels below and the path of the active-set check. They share the solver's store of held
rows and bound vectors, whose invariant (the bounds of every level a prefix of the vectors,
its held rows a prefix of the store: views, not copies) is kept in one place. A level's
workspace (:mod:`~vendemmia.hqp.workspace`), the fallbacks after a refused answer
(:mod:`~vendemmia.hqp.fallbacks`) and a level's values (:mod:`~vendemmia.hqp.level_values`)
live in their own modules.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from time import perf_counter
from typing import NamedTuple

import daqp
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import InputError
from vendemmia.hqp.active_set import (
    AT_LOWER,
    AT_UPPER,
    DAQP_INF,
    FREE,
    MIN_RELATIVE_EPS,
    clamp_and_certify,
    clamp_box,
)
from vendemmia.hqp.fallbacks import LevelFallbacks
from vendemmia.hqp.level import Level
from vendemmia.hqp.level_values import (
    DAQP_OPTIMAL,
    Accepted,
    LevelSolution,
    Slack,
    accept_solution,
    daqp_reason,
    equilibrated,
    inverse_row_norms,
    leaves_no_slack,
    level_size,
    level_slack,
)
from vendemmia.hqp.result import HqpResult, LevelReport, LevelStatus
from vendemmia.hqp.workspace import Workspace
from vendemmia.validation import FloatArray, as_positive, is_plain_float_array, real_array

__all__ = ["CheckBuffers", "HierarchicalSolver"]

_OPTIMAL = LevelStatus.OPTIMAL
_RELAXED = LevelStatus.RELAXED
_FAILED = LevelStatus.SOLVER_FAILED
# A held inequality band narrower than this (normalised) gets stiffness like an equality row:
# the stiffness then changes the cost by at most ½(1e-6)² per row.
_THIN_BAND = 1e-6
# A held inequality row whose optimal slack exceeds this (relative) is violated, hence pinned.
_PINNED = 1e-6
# DAQP's proximal regularisation for the fallback (see HierarchicalSolver.__init__); DAQP
# raises it to 3e-6 times the largest curvature anyway.
_EPS_PROX = 1e-6
_STRONG_EPS_PROX = 1e-3  # the last resort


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


class HierarchicalSolver(LevelFallbacks):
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

    def _hold(self, level: Level, x: FloatArray, slack: Slack, stores: tuple, relaxed: bool,
              widenable: list[slice]) -> tuple[int, int]:
        """Append the rows of the solved ``level`` to the held rows, in bands of ``±δ``
        around their values at ``x`` (shifted by the optimal slack ``w`` for inequality
        rows), and the rows that cannot move to the stiff rows; return the new counts."""
        n = self.n
        held, stiff, neg_centre, k, k_s = stores
        bl, bu = self._bl, self._bu
        delta = self._delta
        ax, w = slack.ax, slack.w
        shared = stiff is held
        first = n + k
        Ae = level.eq_matrix
        C = level.ineq_matrix
        m_e = level._m_eq
        m_i = level._m_ineq
        if m_e:
            inv = inverse_row_norms(Ae)  # (a zero row stays zero)
            rows = np.multiply(Ae, inv[:, None], out=stiff[k_s : k_s + m_e])
            if not shared:
                held[k : k + m_e] = rows
            centre = ax * inv
            np.negative(centre, out=neg_centre[k_s : k_s + m_e])
            np.subtract(centre, delta, out=bl[n + k : n + k + m_e])
            np.add(centre, delta, out=bu[n + k : n + k + m_e])
            k += m_e
            k_s += m_e
        if m_i:
            inv = inverse_row_norms(C)
            rows = np.multiply(C, inv[:, None], out=held[k : k + m_i])
            # Shift the band by the optimal slack w*, in normalised units.
            cl = level.ineq_lower
            cu = level.ineq_upper
            band = cl - w
            band *= inv
            np.subtract(band, delta, out=bl[n + k : n + k + m_i])
            band = cu - w
            band *= inv
            np.add(band, delta, out=bu[n + k : n + k + m_i])
            # Stiffness, as for equality rows, for the rows that cannot move: a (nearly)
            # two-sided equality, l ≈ u, and a violated row (moving it towards its band
            # would shrink the optimal slack w*). The threshold keeps the sub-1e-6
            # violations that the Tikhonov term leaves on satisfiable rows out.
            cx = C @ x
            stuck = (cu - cl) * inv <= _THIN_BAND
            stuck |= np.abs(w) > _PINNED * (1.0 + np.abs(cx))
            stuck = np.flatnonzero(stuck)
            if stuck.size:
                stiff[k_s : k_s + stuck.size] = rows[stuck]
                centre = cx[stuck] * inv[stuck]
                np.negative(centre, out=neg_centre[k_s : k_s + stuck.size])
                k_s += stuck.size
            k += m_i
        if relaxed:
            widenable.append(slice(first, n + k))
        return k, k_s

    def _level_qp(self, ws: Workspace, level: Level, stores: tuple, x_prev: FloatArray | None,
                  box: tuple[FloatArray, FloatArray], widenable: list[slice],
                  refine: bool = False) -> LevelSolution:
        """Solve one level's QP (module docstring) in the workspace ``ws``, the rows held so
        far in ``stores``; DAQP first (warm), then the fallbacks of :meth:`_recover` and
        :meth:`_null_space_qp`. A solution is accepted only when DAQP reports it optimal,
        it is finite and it keeps every held row inside its band (:func:`accept_solution`). With
        ``refine`` (an infeasible level of widely spread row scales), a solution whose ε was
        raised above the solver's is refined (:meth:`_refine`), and the exact solve of
        :meth:`_null_space_qp` replaces it if its slack is lower."""
        k = stores[3]
        if ws.key != (level._m_eq, level._m_ineq, k, stores[4]):
            ws.allocate(self.n, level._m_eq, level._m_ineq, k, stores[4], self.regularization)
        H, f = self._level_cost(ws, level, stores)
        A, lower, upper = self._level_constraints(ws, level, stores, widenable)
        flag, z, iterations, lam = self._daqp(ws, H, f, A, lower, upper)
        accepted = None
        if flag == DAQP_OPTIMAL:
            accepted = accept_solution(z[: self.n] if level._m_ineq else z, level,
                                       A[:k, : self.n], lower, upper, box)
        if accepted is not None and refine:
            accepted = self._refined(ws, level, accepted, H, f, A[:k, : self.n], lower, upper,
                                     stores, x_prev, box)
        if accepted is not None:
            ws.note_success()
            self._keep_widened_holds(lower, upper, k)
            return LevelSolution(accepted, iterations, lam, "")
        retry = self._recover(ws, level, H, f, A, upper, lower, k, widenable, x_prev, box,
                              looser=False)
        if retry is None:  # exact, before any hold is loosened
            retry = self._null_space_qp(level, stores, lower, upper, x_prev, box)
        if retry is None:
            retry = self._recover(ws, level, H, f, A, upper, lower, k, widenable, x_prev,
                                  box, looser=True)
        if retry is None:
            return LevelSolution(None, iterations, None,
                                 f"DAQP {daqp_reason(flag)}; every fallback failed")
        accepted, iterations = retry
        self._keep_widened_holds(lower, upper, k)
        return LevelSolution(accepted, iterations, None, "")

    def _keep_widened_holds(self, lower: FloatArray, upper: FloatArray, k: int) -> None:
        """A solution that satisfies widened holds only (``lower``/``upper`` copies of the
        bound vectors): keep those bands for the levels below."""
        if lower.base is not self._bl and k:
            n = self.n
            self._bl[n : n + k] = lower[n : n + k]
            self._bu[n : n + k] = upper[n : n + k]

    def _level_cost(self, ws: Workspace, level: Level, stores: tuple,
                    ) -> tuple[FloatArray, FloatArray]:
        """The level's Hessian and gradient: [H; f] = augᵀ aug[:, :n] with aug = [√ε I, 0;
        A, −b; Â_stiff, −ĉ_stiff], the last block the stiffness term over the held rows that
        cannot move (module docstring)."""
        n = self.n
        _, stiff, neg_centre, _, k_s = stores
        aug = ws.aug
        m_e = level._m_eq
        if m_e:
            aug[n : n + m_e, :n] = level.eq_matrix
            np.negative(level.eq_target, out=aug[n : n + m_e, n])
            # ε, but at least MIN_RELATIVE_EPS times the mean curvature ‖A‖²_F / n: with
            # large rows (a Jacobian times a gain of 1e4, say) an absolute ε would sink
            # below the rounding of AᵀA and leave H numerically singular.
            eps = max(self.regularization,
                      MIN_RELATIVE_EPS * float(np.vdot(level.eq_matrix, level.eq_matrix)) / n)
            if eps != ws.eps:
                ws.diagonal[:] = math.sqrt(eps)
                ws.eps = eps
        if k_s:
            aug[n + m_e :, :n] = stiff[:k_s]
            aug[n + m_e :, n] = neg_centre[:k_s]
        gram = ws.gram
        np.matmul(aug.T, ws.cols, out=gram)
        if not level._m_ineq:
            return gram[:n], gram[n]
        ws.hess[:n, :n] = gram[:n]
        ws.grad[:n] = gram[n]
        return ws.hess, ws.grad

    def _level_constraints(self, ws: Workspace, level: Level, stores: tuple,
                           widenable: list[slice]) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The level's constraint rows and their bounds (after the box's simple bounds): the
        held rows, then the level's own rows [C, I]; the holds widened while the workspace
        needs it (see :meth:`_recover`)."""
        n = self.n
        held, k = stores[0], stores[3]
        bl, bu = self._bl, self._bu
        if level._m_ineq:
            A = ws.rows
            A[:k, :n] = held[:k]
            A[k:, :n] = level.ineq_matrix
            end = n + k + level._m_ineq
            bl[n + k : end] = level.ineq_lower
            bu[n + k : end] = level.ineq_upper
        else:
            A = held[:k]
            end = n + k
        lower, upper = bl[:end], bu[:end]
        if ws.widen > 1.0 and widenable:
            extra = (ws.widen - 1.0) * self.hold_tolerance
            lower, upper = lower.copy(), upper.copy()
            for rows in widenable:
                lower[rows] -= extra
                upper[rows] += extra
        return A, lower, upper

    def _daqp(self, ws: Workspace, H: FloatArray, f: FloatArray, A: FloatArray,
              lower: FloatArray, upper: FloatArray,
              ) -> tuple[int, FloatArray | None, int, FloatArray | None]:
        """DAQP on the level in its workspace's model (set up afresh, or updated in place
        and so warm-started): its exit flag, solution, iterations and multipliers."""
        model = ws.model
        if model is None:
            model = ws.model = daqp.Model()
            model.settings = self._settings
            flag = model.setup(H, f, A, upper, lower, ws.sense)[0]
        elif lower.shape[0] > self.n:
            flag = model.update(H=H, f=f, A=A, bupper=upper, blower=lower)
        else:  # no constraint rows: DAQP fails to update an empty matrix
            flag = model.update(H=H, f=f, bupper=upper, blower=lower)
        if flag < 0:
            return flag, None, 0, None
        z, _, flag, info = model.solve()
        return flag, z, info["iterations"], info["lam"]

    def _refined(self, ws: Workspace, level: Level, accepted: Accepted, H: FloatArray,
                 f: FloatArray, held_rows: FloatArray, lower: FloatArray, upper: FloatArray,
                 stores: tuple, x_prev: FloatArray | None, box: tuple[FloatArray, FloatArray],
                 ) -> Accepted:
        """An infeasible level of widely spread row scales, the one case where DAQP's optimum
        is inaccurate (ill-conditioned in its own scaling): a raised ε's bias removed
        (:meth:`_refine`), then the exact solve in the null space of the holds tried too,
        and the lower slack kept."""
        if ws.eps > self.regularization:
            accepted = self._refine(ws.model, level, ws.eps, accepted, H, f, held_rows, lower,
                                    upper, box)
        exact = self._null_space_qp(level, stores, lower, upper, x_prev, box)
        if exact is not None and exact[0].slack.value < accepted.slack.value:
            return exact[0]
        return accepted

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

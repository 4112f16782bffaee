"""What the cascade does when DAQP fails on a level, or leaves a relaxed level inaccurate.

:class:`LevelFallbacks` holds the attempts of :class:`~vendemmia.hqp.HierarchicalSolver`
after DAQP's first answer on a level is refused (:meth:`LevelFallbacks._recover`, in fresh
workspaces: the same problem, stretched holds, DAQP's proximal mode, widened holds, no
Tikhonov term, a strong proximal regularisation), the exact solve in the null space of the
holds (:meth:`LevelFallbacks._null_space_qp`, quadprog) and the proximal steps that remove a
raised Tikhonov weight's bias from a relaxed level (:meth:`LevelFallbacks._refine`). Each
returns a solution only once :func:`~vendemmia.hqp.level_values.accept_solution` accepted it.
"""

from __future__ import annotations

import daqp
import numpy as np

from vendemmia.hqp.level import Level
from vendemmia.hqp.level_values import (
    DAQP_OPTIMAL,
    Accepted,
    accept_solution,
    leaves_no_slack,
)
from vendemmia.hqp.null_space import solve_in_null_space
from vendemmia.hqp.workspace import Workspace
from vendemmia.validation import FloatArray

__all__ = ["LevelFallbacks"]

# Widening factors of the holds tried when DAQP fails on a degenerate level.
_WIDENINGS = (10.0, 100.0, 1000.0)
# Proximal steps at most that remove a raised ε's bias (LevelFallbacks._refine).
_REFINEMENTS = 4


def _widened(lower: FloatArray, upper: FloatArray, widenable: list[slice],
             extra: float) -> tuple[FloatArray, FloatArray]:
    """Copies of the bounds with the rows of ``widenable`` widened by ``extra`` each way."""
    lower, upper = lower.copy(), upper.copy()
    for rows in widenable:
        lower[rows] -= extra
        upper[rows] += extra
    return lower, upper


class LevelFallbacks:
    """The fallbacks of the module docstring, as methods of the solver (they read its
    ``n``, tolerances, DAQP settings and box)."""

    n: int
    hold_tolerance: float
    slack_tolerance: float
    _settings: dict
    _proximal_settings: dict
    _strong_proximal_settings: dict

    def _recover(
        self,
        ws: Workspace,
        level: Level,
        H: FloatArray,
        f: FloatArray,
        A: FloatArray,
        bupper: FloatArray,
        blower: FloatArray,
        n_held: int,
        widenable: list[slice],
        x_prev: FloatArray | None,
        box: tuple[FloatArray, FloatArray],
        looser: bool,
    ) -> tuple[Accepted, int] | None:
        """Solve a level again after DAQP failed on it; return ``None`` if it fails again.
        Without ``looser`` the attempts 1–3 below, with it 4–6 (the caller tries the exact
        null-space solve between the two).

        DAQP can declare a feasible level infeasible (or cycle) when it is degenerate, that
        is when more constraints are active than the dimension of the space they span
        (e.g. held rows that are linearly dependent on the bounds active at the previous
        iterate: joints at their limits under a relaxed task), and more readily the thinner
        the held bands; or when the warm start from the previous call misleads it. A level
        can also be slightly infeasible: DAQP may leave a bound violated by ~1e-6 along a
        direction of curvature ``ε``, and clipping its solution into the box moves it off
        the thin bands that were centred on it. The attempts, each in a fresh workspace:

        1. the same problem;
        2. the held bands stretched to contain the previous iterate, which makes the level
           feasible (a level above may lose what the clip took);
        3. that in DAQP's proximal mode, which solves a sequence of better-conditioned
           problems and copes with most degenerate levels, though less accurately;
        4. the holds of relaxed levels widened to 10δ, 100δ, then 1000δ (in normalised row
           units: such a level may lose that much more). The widening stays for the levels
           below, which start from a point that satisfies only the wider bands;
        5. the problem without the Tikhonov term, whose semidefinite Hessian DAQP 0.11
           regularises itself by proximal iterations (the minimiser then ignores the
           minimum-norm preference, but every hold stands);
        6. the proximal mode with a strong regularisation, 1e-3.

        A workspace that succeeds is kept for the next solves, with its mode and widening,
        until ``CALM_SOLVES`` solves in a row succeed: then the plain mode and a tenfold
        thinner band are tried again (a degenerate configuration tends to last a while).
        """
        n = self.n
        ws.model = None
        held = slice(n, n + n_held)
        attempts = self._recovery_attempts(ws, H, A, bupper, blower, n_held, widenable,
                                           x_prev, looser)
        for settings, hessian, (lo, hi), factor in attempts:
            if factor > ws.widen:
                lo, hi = _widened(lo, hi, widenable, (factor - ws.widen) * self.hold_tolerance)
            model = daqp.Model()
            model.settings = settings
            if model.setup(hessian, f, A, hi, lo, ws.sense)[0] < 0:
                continue
            z, _, flag, info = model.solve()
            if flag != DAQP_OPTIMAL:
                continue
            accepted = accept_solution(z[:n] if level._m_ineq else z, level, A[:n_held, :n],
                                       lo, hi, box)
            if accepted is None:
                continue
            if hessian is H:
                # Keep the workspace (warm) for the next solves; a proximal one only until
                # CALM_SOLVES of them in a row succeed (a degenerate configuration tends
                # to last, but the plain mode is the more accurate).
                ws.model = model
                if settings is self._proximal_settings:
                    ws.proximal = True
                    ws.calm = 0
            if lo is not blower:
                # x satisfies the stretched or widened holds only: keep them for the
                # levels below (and the widening for this level in the next solves).
                blower[held] = lo[held]
                bupper[held] = hi[held]
            if factor > ws.widen:
                ws.widen = factor
                ws.calm = 0
            return accepted, info["iterations"]
        return None

    def _recovery_attempts(
        self,
        ws: Workspace,
        H: FloatArray,
        A: FloatArray,
        bupper: FloatArray,
        blower: FloatArray,
        n_held: int,
        widenable: list[slice],
        x_prev: FloatArray | None,
        looser: bool,
    ) -> list[tuple[dict, FloatArray, tuple, float]]:
        """The attempts of :meth:`_recover` (1–3, or 4–6 ``looser``), each as (DAQP settings,
        Hessian, (lower, upper) bounds, hold widening factor); the held bands stretched to
        contain the previous iterate ``x_prev`` from attempt 2 on."""
        n = self.n
        delta = self.hold_tolerance
        held = slice(n, n + n_held)
        base_lo, base_hi = blower, bupper
        if n_held and x_prev is not None:
            values = A[:n_held, :n] @ x_prev
            base_lo, base_hi = blower.copy(), bupper.copy()
            np.minimum(base_lo[held], values - delta, out=base_lo[held])
            np.maximum(base_hi[held], values + delta, out=base_hi[held])
        semidefinite = H.copy()
        semidefinite[range(n), range(n)] -= ws.eps  # the ε of this level
        if not looser:
            return [
                (self._settings, H, (blower, bupper), ws.widen),
                (self._settings, H, (base_lo, base_hi), ws.widen),
                (self._proximal_settings, H, (base_lo, base_hi), ws.widen),
            ]
        attempts: list[tuple[dict, FloatArray, tuple, float]] = [
            (self._settings, H, (base_lo, base_hi), wider)
            for wider in _WIDENINGS
            if wider > ws.widen and widenable
        ]
        attempts.append((self._settings, semidefinite, (base_lo, base_hi), ws.widen))
        attempts.append((self._strong_proximal_settings, H, (base_lo, base_hi), ws.widen))
        return attempts

    def _refine(self, model: daqp.Model, level: Level, eps: float, accepted: Accepted,
                H: FloatArray, f: FloatArray, held_rows: FloatArray, lower: FloatArray,
                upper: FloatArray, box: tuple[FloatArray, FloatArray]) -> Accepted:
        """Remove the bias of a raised Tikhonov weight ``ε`` from a relaxed level's
        solution by proximal steps: the level solved again with ``½ε‖x − x_j‖²`` in place
        of ``½ε‖x‖²`` (only the linear term changes, ``f − ε x_j``, so DAQP starts from the
        same active set). With rows of very different scales, ``ε`` (relative to the mean
        curvature) outweighs the curvature of the small rows, and each step divides their
        error by about ``1 + σ²/ε``. Stops when the slack no longer shrinks, after
        ``_REFINEMENTS`` steps, or at the first step DAQP or the holds refuse."""
        if leaves_no_slack(level, accepted.x, self.slack_tolerance):
            return accepted
        n = self.n
        base = f.copy()
        for _ in range(_REFINEMENTS):
            f[:n] = base[:n] - eps * accepted.x
            if model.update(f=f) < 0:
                break
            z, _, flag, _ = model.solve()
            if flag != DAQP_OPTIMAL:
                break
            step = accept_solution(z[:n].copy(), level, held_rows, lower, upper, box)
            if step is None or not step.slack.value < accepted.slack.value * (1.0 - 1e-9):
                break
            accepted = step
        f[:] = base
        return accepted

    def _null_space_qp(self, level: Level, stores: tuple, lower: FloatArray,
                       upper: FloatArray, x_prev: FloatArray | None,
                       box: tuple[FloatArray, FloatArray]) -> tuple[Accepted, int] | None:
        """The exact fallback (:mod:`vendemmia.hqp.null_space`): the level solved with the
        held rows that cannot move eliminated, from the previous iterate; ``(x, 0)`` if its
        solution keeps every hold, else None (also when quadprog is not installed)."""
        n = self.n
        held, stiff, _, k, k_s = stores
        x0 = np.minimum(np.maximum(0.0, box[0]), box[1]) if x_prev is None else x_prev
        x, _ = solve_in_null_space(level, stiff[:k_s], held[:k], lower[n : n + k],
                                   upper[n : n + k], x0, box[0], box[1])
        if x is None:
            return None
        accepted = accept_solution(x, level, held[:k], lower, upper, box)
        return None if accepted is None else (accepted, 0)

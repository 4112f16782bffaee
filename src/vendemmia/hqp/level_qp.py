"""One level's QP of the cascade (``vendemmia.hqp.solver``'s module docstring): its cost,
its constraint rows and bounds, the DAQP call, and the holds it leaves for the levels below.

:class:`LevelQp` holds these as methods of :class:`~vendemmia.hqp.HierarchicalSolver`: they
read and write the solver's store of held rows and its bound vectors (``_bl``, ``_bu``: the
box, then one entry per held row, so the bounds of every level are a prefix of them), and
fall back on :class:`~vendemmia.hqp.fallbacks.LevelFallbacks` when DAQP's answer is refused.
"""

from __future__ import annotations

import math

import daqp
import numpy as np

from vendemmia.hqp.active_set import MIN_RELATIVE_EPS
from vendemmia.hqp.fallbacks import LevelFallbacks
from vendemmia.hqp.level import Level
from vendemmia.hqp.level_values import (
    DAQP_OPTIMAL,
    Accepted,
    LevelSolution,
    Slack,
    accept_solution,
    daqp_reason,
    inverse_row_norms,
)
from vendemmia.hqp.workspace import Workspace
from vendemmia.validation import FloatArray

__all__ = ["LevelQp"]

# A held inequality band narrower than this (normalised) gets stiffness like an equality row:
# the stiffness then changes the cost by at most ½(1e-6)² per row.
_THIN_BAND = 1e-6
# A held inequality row whose optimal slack exceeds this (relative) is violated, hence pinned.
_PINNED = 1e-6


class LevelQp(LevelFallbacks):
    """The level's QP of the module docstring, as methods of the solver (they read its ``n``,
    ``regularization``, hold tolerance ``δ``, DAQP settings and bound vectors)."""

    n: int
    regularization: float
    _delta: float
    _bl: FloatArray
    _bu: FloatArray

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

"""A plain baseline of the HQP cascade (paper Eq. 4) through ``qpsolvers.solve_qp``.

It solves the same hierarchy as :class:`vendemmia.hqp.HierarchicalSolver`, but the textbook
way, for benchmarks that compare speed and agreement: every level is a fresh QP in
``z = [x; w_e; w_i]`` with one explicit slack per row,

    min ½‖w_e‖² + ½‖w_i‖² + ½ε‖x‖²
    s.t. A_i x − w_e = b_i,  l_i ≤ C_i x + w_i ≤ u_i,  lo ≤ x ≤ hi,

and each higher level ``k`` is held at its optimal slack as a band of half-width ``δ`` around
``A_k x*_k`` for its equality rows and as ``l_k − w*_k − δ ≤ C_k x ≤ u_k − w*_k + δ`` for its
inequality rows (bands rather than equalities, since held rows may be linearly dependent).

No workspace is kept and nothing is tuned for speed. ``qpsolvers`` (and the backend solver:
``quadprog`` or ``osqp``) is an optional dependency, imported here only.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import InputError
from vendemmia.hqp.level import Level
from vendemmia.validation import FloatArray, as_array, as_positive

__all__ = ["CascadeResult", "solve_cascade"]

SUPPORTED_SOLVERS = ("quadprog", "osqp")
OSQP_DEFAULTS: dict[str, Any] = {
    "eps_abs": 1e-7,
    "eps_rel": 1e-7,
    "polishing": True,
    "max_iter": 20000,
}


class CascadeResult(NamedTuple):
    """Result of :func:`solve_cascade`.

    Attributes:
        x: the solution (the previous iterate where a level failed), clipped into the box.
        slack_norms: per level, ``sqrt(‖A x_i − b‖² + ‖w‖²)`` at that level's iterate.
        failed: per level, whether the backend solver failed on it (the level is skipped).
    """

    x: FloatArray
    slack_norms: tuple[float, ...]
    failed: tuple[bool, ...]


def _two_sided(
    rows: FloatArray, lower: FloatArray, upper: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Return ``(G, h)`` with ``G z ≤ h`` for ``lower ≤ rows z ≤ upper``, infinite sides
    dropped (quadprog cannot take infinite bounds)."""
    up = np.isfinite(upper)
    down = np.isfinite(lower)
    return np.vstack([rows[up], -rows[down]]), np.concatenate([upper[up], -lower[down]])


def solve_cascade(
    levels: Sequence[Level],
    lower: ArrayLike,
    upper: ArrayLike,
    *,
    solver: str = "quadprog",
    regularization: float = 1e-9,
    hold_tolerance: float = 1e-9,
    **solver_options: Any,
) -> CascadeResult:
    """Solve the hierarchy ``levels`` under ``lower ≤ x ≤ upper`` with ``qpsolvers``.

    Args:
        levels: the priority levels, highest first, all with the same number of columns.
        lower, upper: the box (``±inf`` allowed, ``lower ≤ upper``).
        solver: ``"quadprog"`` (exact active set) or ``"osqp"`` (ADMM, inexact).
        regularization: Tikhonov weight ``ε`` on ``½‖x‖²``.
        hold_tolerance: half-width ``δ`` of the bands that hold the higher levels.
        solver_options: passed on to ``qpsolvers.solve_qp``. For OSQP the defaults are
            ``eps_abs = eps_rel = 1e-7``, ``polishing=True`` and ``max_iter=20000``: tighter
            tolerances make OSQP end "solved inaccurate" (a failure here) on many levels.

    Raises:
        InputError: on malformed input or an unsupported solver.
    """
    import qpsolvers  # optional dependency
    from scipy import sparse

    if solver not in SUPPORTED_SOLVERS:
        raise InputError("solver", f"expected one of {SUPPORTED_SOLVERS}, got {solver!r}")
    if solver == "osqp":
        solver_options = {**OSQP_DEFAULTS, **solver_options}
    eps = as_positive("regularization", regularization)
    delta = as_positive("hold_tolerance", hold_tolerance)
    if not levels:
        raise InputError("levels", "needs at least one level")
    n = levels[0].n
    for index, level in enumerate(levels):
        if not isinstance(level, Level):
            raise InputError(f"levels[{index}]", f"expected a Level, got {type(level).__name__}")
        if level.n != n:
            raise InputError(f"level {level.name!r}", f"has {level.n} columns, expected {n}")
    lo = as_array("lower", lower, (n,), allow_inf=True)
    hi = as_array("upper", upper, (n,), allow_inf=True)
    if not (lo <= hi).all():
        raise InputError("lower", "must not exceed upper")

    held_g: list[FloatArray] = []  # held rows as G x ≤ h (x columns only)
    held_h: list[FloatArray] = []
    x = np.clip(np.zeros(n), lo, hi)
    norms: list[float] = []
    failed: list[bool] = []
    box_g, box_h = _two_sided(np.eye(n), lo, hi)

    for level in levels:
        P, q, G, h, A_eq, b_eq = _level_problem(level, n, eps, box_g, box_h, held_g, held_h)
        if solver == "osqp":  # OSQP takes sparse matrices (it would convert them anyway)
            P, G = sparse.csc_matrix(P), sparse.csc_matrix(G)
            if A_eq is not None:
                A_eq = sparse.csc_matrix(A_eq)
        try:
            with warnings.catch_warnings():
                # osqp 1.x announces a change of its raise_error default on every solve
                warnings.filterwarnings("ignore", "The default value of raise_error")
                z = qpsolvers.solve_qp(
                    P, q, G, h, A_eq, b_eq, solver=solver, verbose=False, **solver_options
                )
        except Exception:  # the backends raise assorted errors on failure
            z = None
        ok = z is not None and bool(np.isfinite(z).all())
        if ok:
            assert z is not None
            x = np.clip(z[:n], lo, hi)
        eq_norm, ineq_norm = level.slack(x)
        norms.append(math.hypot(eq_norm, ineq_norm))
        failed.append(not ok)
        if not ok:
            continue
        _hold(level, x, delta, held_g, held_h)
    return CascadeResult(x, tuple(norms), tuple(failed))


def _level_problem(
    level: Level, n: int, eps: float, box_g: FloatArray, box_h: FloatArray,
    held_g: list[FloatArray], held_h: list[FloatArray],
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray | None,
           FloatArray | None]:
    """The level's QP in ``z = [x; w_e; w_i]`` (module docstring) as ``qpsolvers`` takes it:
    ``(P, q, G, h, A_eq, b_eq)``, the box and the held rows of the levels above in ``G z ≤
    h`` (``A_eq``, ``b_eq`` None without equality rows)."""
    m_e, m_i = level.n_eq, level.n_ineq
    n_z = n + m_e + m_i
    P = np.diag(np.concatenate([np.full(n, eps), np.ones(m_e + m_i)]))
    q = np.zeros(n_z)
    blocks_g = [np.hstack([box_g, np.zeros((box_g.shape[0], m_e + m_i))])]
    blocks_h = [box_h]
    for g, h in zip(held_g, held_h, strict=True):
        blocks_g.append(np.hstack([g, np.zeros((g.shape[0], m_e + m_i))]))
        blocks_h.append(h)
    A_eq = b_eq = None
    if m_e:
        assert level.eq_matrix is not None and level.eq_target is not None
        A_eq = np.hstack([level.eq_matrix, -np.eye(m_e), np.zeros((m_e, m_i))])
        b_eq = level.eq_target
    if m_i:
        assert level.ineq_matrix is not None
        assert level.ineq_lower is not None and level.ineq_upper is not None
        rows = np.hstack([level.ineq_matrix, np.zeros((m_i, m_e)), np.eye(m_i)])
        g, h = _two_sided(rows, level.ineq_lower, level.ineq_upper)
        blocks_g.append(g)
        blocks_h.append(h)
    return P, q, np.vstack(blocks_g), np.concatenate(blocks_h), A_eq, b_eq


def _hold(level: Level, x: FloatArray, delta: float, held_g: list[FloatArray],
          held_h: list[FloatArray]) -> None:
    """Hold the solved ``level`` at its optimal slack at ``x``: append its rows, in bands of
    half-width ``δ`` (times each row's norm), to ``held_g``/``held_h`` (``G x ≤ h``)."""
    if level.n_eq:
        assert level.eq_matrix is not None
        widths = delta * np.linalg.norm(level.eq_matrix, axis=1)
        centre = level.eq_matrix @ x
        g, h = _two_sided(level.eq_matrix, centre - widths, centre + widths)
        held_g.append(g)
        held_h.append(h)
    if level.n_ineq:
        assert level.ineq_matrix is not None
        assert level.ineq_lower is not None and level.ineq_upper is not None
        cx = level.ineq_matrix @ x
        w = np.clip(cx, level.ineq_lower, level.ineq_upper) - cx
        widths = delta * np.linalg.norm(level.ineq_matrix, axis=1)
        g, h = _two_sided(
            level.ineq_matrix,
            level.ineq_lower - w - widths,
            level.ineq_upper - w + widths,
        )
        held_g.append(g)
        held_h.append(h)

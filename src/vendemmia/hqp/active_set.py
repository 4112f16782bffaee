"""Exact check of a guessed active set for an all-equality hierarchy under a box (Eq. 4).

One module (≈ 450 lines) on purpose: the check is one compiled algorithm whose steps are
inlined into one kernel (``inline="always"``) and share its tuples of arrays; the steps are
already separate functions, and moving them apart would change nothing but where to read them.

In a control loop the hierarchy changes little from one tick to the next, and so does the set
of joints that sit on their velocity bounds at each level of the cascade. Given, per level, a
guess of that set (from the previous tick), the level's QP

    min_x  ½‖A_i x − b_i‖² + ½ε_i‖x‖²
    s.t.   E x = e                        (the rows of the levels above, held at their values)
           x_j = lo_j or hi_j, j guessed active;   lo ≤ x ≤ hi

reduces to one linear KKT system on the free variables, solved here with two Cholesky
factorisations (the range-space method: ``M = A_Fᵀ A_F + ε I``, then the Schur complement
``S = E_F M⁻¹ E_Fᵀ``). The guess is right, and the solution is *the* optimum of that level of
the cascade (its cost is strictly convex), exactly when

* every free variable lies inside its bounds (primal feasibility), and
* every fixed variable's bound multiplier ``ν_j = −(∇f_i + Eᵀλ)_j`` pushes the right way:
  ``∇f_i + Eᵀλ ≤ 0`` at an upper bound, ``≥ 0`` at a lower bound (dual feasibility),

which are the KKT conditions of the level's QP. A level that passes needs no QP solve. When
a condition fails the guess is corrected where it failed (a free variable beyond a bound is
fixed at it, a fixed variable pulled away from its bound is freed) and the level is checked
again, ``_ATTEMPTS`` checks in all: a joint reaching or leaving a limit between two ticks
costs one more check, not a QP. The first level that still fails (or whose system is
singular or badly conditioned, or whose multipliers are not unique) stops the check, and
the caller solves the hierarchy with DAQP instead. The holds here are exact equalities
(within the hold tolerance δ) where the DAQP cascade keeps held rows within a band of
``±δ``: the two agree to that tolerance.

Compiled with Numba; the inputs and outputs are plain float64/int8 arrays owned by the caller
(the solver), the scratch arrays are allocated per call.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from vendemmia.hqp.cholesky import FAST, backward, cholesky, cholesky_dropping, forward
from vendemmia.validation import FloatArray

__all__ = [
    "AT_LOWER",
    "AT_UPPER",
    "DAQP_INF",
    "FREE",
    "MIN_RELATIVE_EPS",
    "certify_equality_cascade",
    "clamp_and_certify",
    "clamp_box",
]

FREE = 0
AT_LOWER = -1
AT_UPPER = 1

#: Tikhonov weight relative to a level's mean curvature ‖A‖²_F / n, at least (below that, ε
#: would drown in the rounding of AᵀA).
MIN_RELATIVE_EPS = 3e-11
#: Bounds at or beyond ±1e30 are absent (DAQP's convention).
DAQP_INF = 1e30
# The steps of a level's check are inlined into it (``inline="always"``): called, each would
# pass its tuples of arrays by value and count their references, which made the check 70 %
# slower (measured on the control benchmark's hierarchies, 18 µs → 32 µs a check).
# Outcomes of one level's check, and how many corrected guesses a level may try.
_OK = 0
_CORRECTED = 1
_GIVE_UP = 2
_ATTEMPTS = 3
# Relative tolerances of the two KKT checks.
_PRIMAL_TOL = 1e-12
_DUAL_TOL = 1e-11


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy", inline="always")
def _level(level: int, problem: tuple, tolerances: tuple, state: tuple,
           scratch: tuple) -> int:
    """Solve one level under ``guess[level]`` and check its KKT conditions: _OK (solution in
    ``x_levels[level]``), _CORRECTED (the guess was wrong and is corrected: a violated free
    variable fixed at its bound, a fixed one with a wrong-sign multiplier freed) or _GIVE_UP
    (a singular or badly conditioned system).

    ``problem`` is (rows, targets, offsets, lower, upper), ``tolerances`` (ε, δ), ``state``
    (guess, x_levels, norms2) as in :func:`certify_equality_cascade`; ``scratch`` the work
    arrays (see there)."""
    nf = _fix_guessed(level, problem, state, scratch)
    if nf < 0:
        return _GIVE_UP
    eps = _normal_equations(level, nf, problem, tolerances, state, scratch)
    degenerate = _solve_kkt(level, nf, problem, state, scratch)
    if degenerate < 0:
        return _GIVE_UP
    outcome = _primal_feasible(level, nf, problem, state, scratch)
    if outcome != _OK:
        return outcome
    if not _holds_kept(level, problem, tolerances, state, scratch):
        return _GIVE_UP
    return _dual_feasible(level, eps, degenerate > 0, problem, state, scratch)


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy", inline="always")
def _fix_guessed(level: int, problem: tuple, state: tuple, scratch: tuple) -> int:
    """Set the variables guessed at a bound to it (x, free variables 0) and list the free
    ones; return how many are free, −1 when a guessed bound is not finite."""
    rows, _, _, lower, upper = problem
    guess = state[0]
    free, x = scratch[0], scratch[2]
    nf = 0
    for j in range(rows.shape[1]):
        value = guess[level, j]
        if value == AT_UPPER:
            x[j] = upper[j]
        elif value == AT_LOWER:
            x[j] = lower[j]
        else:
            free[nf] = j
            nf += 1
            x[j] = 0.0
        if value != FREE and not np.isfinite(x[j]):
            return -1
    return nf


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy", inline="always")
def _normal_equations(level: int, nf: int, problem: tuple, tolerances: tuple, state: tuple,
                      scratch: tuple) -> float:
    """Write M = A_Fᵀ A_F + ε I (lower triangle) and g = A_Fᵀ (b − A_fixed x_fixed), plus the
    stiffness of the held rows Ê_Fᵀ Ê_F (normalised rows) and Ê_Fᵀ ê': constant on the
    feasible set, it leaves the solution alone but gives every held direction unit
    curvature, without which S = E M⁻¹ Eᵀ would mix curvatures ε and 1 (as in the DAQP
    cascade, see vendemmia.hqp.solver). Return the level's ε."""
    rows, targets, offsets, _, _ = problem
    x_levels = state[1]
    free, nonzero, x, M, g, AF = scratch[:6]
    residual, held = scratch[9], scratch[11]
    n = rows.shape[1]
    start = offsets[level]
    rows_i = offsets[level + 1] - start
    p = start  # rows held from the levels above
    # Gather A_F and the residual b − A_fixed x_fixed (x holds 0 on the free entries).
    frobenius2 = 0.0
    for r in range(rows_i):
        s = targets[start + r]
        for j in range(n):
            value = rows[start + r, j]
            frobenius2 += value * value
            s -= value * x[j]
        residual[r] = s
        for a in range(nf):
            AF[r, a] = rows[start + r, free[a]]
    eps = max(tolerances[0], MIN_RELATIVE_EPS * frobenius2 / n)
    for a in range(nf):
        g[a] = 0.0
        for b in range(a + 1):
            M[a, b] = 0.0
    for r in range(p):
        s = 0.0
        norm2 = 0.0
        for j in range(n):
            value = rows[r, j]
            norm2 += value * value
            s += value * (x_levels[level - 1, j] - x[j])
        held[r] = s  # e'_r = E_r x_prev − E_r,fixed x_fixed
        scale = 1.0 / np.sqrt(norm2) if norm2 > 0.0 else 0.0
        for a in range(nf):
            AF[rows_i + r, a] = scale * rows[r, free[a]]
        residual[rows_i + r] = scale * s
    for r in range(rows_i + p):
        # Task rows are sparse (a Jacobian is zero on the other arm's joints, a posture row
        # has one entry): accumulate over the non-zero entries only.
        count = 0
        for a in range(nf):
            if AF[r, a] != 0.0:
                nonzero[count] = a
                count += 1
        res = residual[r]
        for c in range(count):
            a = nonzero[c]
            value = AF[r, a]
            g[a] += value * res
            for d in range(c + 1):
                b = nonzero[d]
                M[a, b] += value * AF[r, b]
    for a in range(nf):
        M[a, a] += eps
    return eps


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy", inline="always")
def _solve_kkt(level: int, nf: int, problem: tuple, state: tuple, scratch: tuple) -> int:
    """Solve the KKT system of the level on the free variables (range-space method): x_F
    into ``g``, the held rows' multipliers into ``lam``. Return −1 when M is not safely
    positive definite, else the number of held rows dropped or nearly dependent (their
    multipliers are then unreliable)."""
    rows, _, offsets, _, _ = problem
    free, M, g, Y, S, lam, dropped, held = (scratch[0], scratch[3], scratch[4], scratch[6],
                                            scratch[7], scratch[8], scratch[10], scratch[11])
    p = offsets[level]
    if not cholesky(M, nf):
        return -1
    forward(M, nf, g)  # g ← u = L⁻¹ g
    degenerate = 0
    if p > 0:
        # Y = L⁻¹ E_Fᵀ (row r of Y is L⁻¹ times held row r on the free variables), the
        # Schur complement S = Yᵀ Y, and λ = S⁻¹ (Yᵀ u − e') where e' = E x_prev −
        # E_fixed x_fixed are the held values less the fixed part.
        for r in range(p):
            s = held[r]
            row = Y[r]
            for a in range(nf):
                row[a] = rows[r, free[a]]
            forward(M, nf, row)
            for a in range(nf):
                s -= row[a] * g[a]
            lam[r] = -s
            for c in range(r + 1):
                other = Y[c]
                t = 0.0
                for a in range(nf):
                    t += row[a] * other[a]
                S[r, c] = t
        # A held row that depends on the others (held rows of a relaxed level, or rows that
        # only move joints fixed at their bounds) is dropped; it is checked at the end.
        degenerate = cholesky_dropping(S, p, dropped)
        for r in range(p):
            if dropped[r]:
                lam[r] = 0.0
        forward(S, p, lam)
        backward(S, p, lam)
        for r in range(p):  # u − Y λ
            row = Y[r]
            value = lam[r]
            for a in range(nf):
                g[a] -= row[a] * value
    backward(M, nf, g)  # x_F = L⁻ᵀ (u − Y λ)
    return degenerate


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy", inline="always")
def _primal_feasible(level: int, nf: int, problem: tuple, state: tuple,
                     scratch: tuple) -> int:
    """Copy the free variables' solution into x, clipped into the bounds; a free variable
    beyond a bound (by more than the primal tolerance) is fixed at it in the guess:
    _CORRECTED; a non-finite one: _GIVE_UP; else _OK."""
    lower, upper = problem[3], problem[4]
    guess = state[0]
    free, x, g = scratch[0], scratch[2], scratch[4]
    corrected = False
    for a in range(nf):
        j = free[a]
        value = g[a]
        lo = lower[j]
        hi = upper[j]
        if value < lo:
            if lo - value > _PRIMAL_TOL * (1.0 + abs(lo)):
                guess[level, j] = AT_LOWER
                corrected = True
            value = lo
        elif value > hi:
            if value - hi > _PRIMAL_TOL * (1.0 + abs(hi)):
                guess[level, j] = AT_UPPER
                corrected = True
            value = hi
        if not np.isfinite(value):
            return _GIVE_UP
        x[j] = value
    return _CORRECTED if corrected else _OK


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy", inline="always")
def _holds_kept(level: int, problem: tuple, tolerances: tuple, state: tuple,
                scratch: tuple) -> bool:
    """Whether every held row holds to the cascade's band at x: the dropped ones
    (consistent, not just dependent) and the others (whose Schur complement may be badly
    conditioned)."""
    rows, offsets = problem[0], problem[2]
    x_levels = state[1]
    x = scratch[2]
    p = offsets[level]
    if p == 0:
        return True
    n = rows.shape[1]
    reach = 1.0
    for j in range(n):
        reach = max(reach, abs(x_levels[level - 1, j]))
    for r in range(p):
        drift = 0.0
        norm2 = 0.0
        for j in range(n):
            drift += rows[r, j] * (x[j] - x_levels[level - 1, j])
            norm2 += rows[r, j] * rows[r, j]
        if abs(drift) > tolerances[1] * reach * np.sqrt(norm2):
            return False
    return True


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy", inline="always")
def _dual_feasible(level: int, eps: float, degenerate: bool, problem: tuple, state: tuple,
                   scratch: tuple) -> int:
    """Dual feasibility of the fixed variables at x: r_j = (Aᵀ(A x − b))_j + ε x_j +
    (Eᵀλ)_j must be ≤ 0 at an upper, ≥ 0 at a lower bound. A wrong sign frees the variable
    in the guess (_CORRECTED; _GIVE_UP when λ is not unique); otherwise the level's solution
    and norms are stored: _OK."""
    rows, targets, offsets, lower, upper = problem
    guess, x_levels, norms2 = state
    x, lam, residual = scratch[2], scratch[8], scratch[9]
    n = rows.shape[1]
    start, stop = offsets[level], offsets[level + 1]
    p = start
    res2 = 0.0
    value2 = 0.0
    for r in range(start, stop):
        s = 0.0
        for j in range(n):
            s += rows[r, j] * x[j]
        value2 += s * s
        s -= targets[r]
        residual[r - start] = s
        res2 += s * s
    corrected = False
    for j in range(n):
        value = guess[level, j]
        if value == FREE or lower[j] == upper[j]:
            continue
        s = eps * x[j]
        magnitude = abs(s)  # the size of the terms summed: the tolerance is relative to it
        for r in range(start, stop):
            term = rows[r, j] * residual[r - start]
            s += term
            magnitude += abs(term)
        for r in range(p):
            term = rows[r, j] * lam[r]
            s += term
            magnitude += abs(term)
        tol = _DUAL_TOL * magnitude
        if (value == AT_UPPER and s > tol) or (value == AT_LOWER and s < -tol):
            if degenerate:
                # With dependent held rows λ is not unique and this λ proves nothing.
                return _GIVE_UP
            guess[level, j] = FREE
            corrected = True
    if corrected:
        return _CORRECTED
    x_levels[level, :] = x
    norms2[level, 0] = res2
    norms2[level, 1] = value2
    return _OK


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy")
def certify_equality_cascade(
    rows: np.ndarray,
    targets: np.ndarray,
    offsets: np.ndarray,
    regularization: float,
    hold_tolerance: float,
    lower: np.ndarray,
    upper: np.ndarray,
    guess: np.ndarray,
    x_levels: np.ndarray,
    norms2: np.ndarray,
) -> int:
    """Solve the cascade level by level under the guessed active sets, as far as they hold.

    Args:
        rows: the equality rows of all levels stacked, shape (m, n); level i owns rows
            ``offsets[i]:offsets[i + 1]``.
        targets: their targets b, shape (m,).
        offsets: level boundaries, shape (h + 1,), offsets[0] = 0, offsets[h] = m.
        regularization: ε; a level gets ε_i = max(ε, 3e-11 ‖A_i‖²_F / n), as in the DAQP
            cascade (see :mod:`vendemmia.hqp.solver`).
        hold_tolerance: δ, how far a held (normalised) row may move, relative to the size
            of x (at least 1).
        lower, upper: the box (finite where a variable is guessed at that bound).
        guess: per level the guessed state of every variable, shape (h, n): FREE, AT_LOWER
            or AT_UPPER.
        x_levels: output, shape (h, n): the solution of every certified level (clipped into
            the box by at most the primal tolerance).
        norms2: output, shape (h, 2): ‖A_i x_i − b_i‖² and ‖A_i x_i‖² of every certified
            level.

    Returns:
        The number of leading levels certified optimal (h when the whole cascade is).
    """
    m, n = rows.shape
    levels = offsets.shape[0] - 1
    free = np.empty(n, dtype=np.int64)
    nonzero = np.empty(n, dtype=np.int64)
    x = np.empty(n)
    M = np.empty((n, n))
    g = np.empty(n)
    AF = np.empty((m, n))  # the level's rows, then the held ones, on the free variables
    Y = np.empty((m, n))  # the held rows on the free variables, then L⁻¹ applied to each
    S = np.empty((m, m))
    lam = np.empty(m)
    residual = np.empty(m)
    dropped = np.zeros(m, dtype=np.bool_)
    held = np.empty(m)
    problem = (rows, targets, offsets, lower, upper)
    tolerances = (regularization, hold_tolerance)
    state = (guess, x_levels, norms2)
    scratch = (free, nonzero, x, M, g, AF, Y, S, lam, residual, dropped, held)
    for level in range(levels):
        for _ in range(_ATTEMPTS):
            outcome = _level(level, problem, tolerances, state, scratch)
            if outcome != _CORRECTED:
                break
        if outcome != _OK:
            return level
    return levels


@nb.njit(cache=True, nogil=True)
def clamp_box(lower: FloatArray, upper: FloatArray, out_lower: FloatArray,
               out_upper: FloatArray) -> bool:
    """Copy the box with infinities as DAQP's ±1e30; False unless ``lower ≤ upper`` holds
    everywhere, which also rejects NaN, lower = +inf and upper = −inf (a clamped ±1e30 cannot
    reach an infinity on the wrong side)."""
    ok = True
    for j in range(lower.shape[0]):
        lo = lower[j]
        hi = upper[j]
        ok &= lo <= hi  # False for NaN
        lo = max(lo, -DAQP_INF)  # only ever raised: lower = +inf stays +inf
        hi = min(hi, DAQP_INF)
        ok &= lo <= hi
        out_lower[j] = lo
        out_upper[j] = hi
    return ok


@nb.njit(cache=True, nogil=True)
def clamp_and_certify(
    lower: FloatArray, upper: FloatArray, box_lower: FloatArray, box_upper: FloatArray,
    rows: FloatArray, targets: FloatArray, offsets: np.ndarray, regularization: float,
    hold_tolerance: float, guess: np.ndarray, x_levels: FloatArray, norms2: FloatArray,
) -> int:
    """:func:`clamp_box` then :func:`certify_equality_cascade` in one call: −1 for a bad
    box, else the number of levels certified."""
    if not clamp_box(lower, upper, box_lower, box_upper):
        return -1
    return certify_equality_cascade(
        rows, targets, offsets, regularization, hold_tolerance, box_lower, box_upper, guess,
        x_levels, norms2,
    )

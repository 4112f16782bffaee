"""Small dense Cholesky factorisations for the active-set check (:mod:`vendemmia.hqp.active_set`).

In place on the lower triangle of a square array, compiled with Numba: a plain factor that
refuses a pivot too small relative to the largest (a system too ill-conditioned to
certify), one that drops the rows linearly dependent on the ones before (held rows of a
relaxed level), and the two triangular solves.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["backward", "cholesky", "cholesky_dropping", "forward"]

# Reassociation lets the compiler vectorise the small dot products; no-NaN/no-Inf
# assumptions are left out, since the callers rely on NaN comparing False.
FAST = {"reassoc", "contract", "nsz"}
# A Cholesky pivot below this fraction of the largest one means a system too ill-conditioned
# to certify (condition number beyond ~1e12): leave that level to DAQP.
_PIVOT_RATIO = 1e-6
# A row whose pivot keeps less than this fraction of its squared norm depends on the rows
# before it.
_DEPENDENT = 1e-10
# Below this fraction a row counts as nearly dependent: its multiplier is unreliable.
_NEARLY_DEPENDENT = 1e-8


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy")
def _pivot(a: np.ndarray, j: int) -> float:
    """What is left of ``a[j, j]`` once the columns before ``j`` are eliminated."""
    d = a[j, j]
    for k in range(j):
        d -= a[j, k] * a[j, k]
    return d


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy")
def _eliminate(a: np.ndarray, j: int, size: int, pivot: float) -> None:
    """Write column ``j`` of L below the diagonal, given its (positive) pivot."""
    d = np.sqrt(pivot)
    a[j, j] = d
    for i in range(j + 1, size):
        s = a[i, j]
        for k in range(j):
            s -= a[i, k] * a[j, k]
        a[i, j] = s / d


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy")
def cholesky(a: np.ndarray, size: int) -> bool:
    """Overwrite the lower triangle of ``a[:size, :size]`` with L, a = L Lᵀ; False when a pivot
    is not safely positive (relative to the largest)."""
    largest = 0.0
    for i in range(size):
        largest = max(largest, a[i, i])
    if not largest > 0.0:
        return False
    floor = (_PIVOT_RATIO * np.sqrt(largest)) ** 2
    for j in range(size):
        d = _pivot(a, j)
        if not d > floor:
            return False
        _eliminate(a, j, size, d)
    return True


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy")
def cholesky_dropping(a: np.ndarray, size: int, dropped: np.ndarray) -> int:
    """Cholesky factor of a positive semidefinite ``a[:size, :size]`` (lower triangle, in
    place) that drops the rows linearly dependent on the ones before: such a row gets a unit
    pivot and no coupling, and ``dropped[j]`` is set. Returns the number of rows dropped or
    nearly dependent (kept, but their multipliers are then unreliable)."""
    nearly = 0
    for j in range(size):
        original = a[j, j]
        d = _pivot(a, j)
        dropped[j] = not d > _DEPENDENT * original
        if not d > _NEARLY_DEPENDENT * original:
            nearly += 1
        if dropped[j]:
            for k in range(j):
                a[j, k] = 0.0
            a[j, j] = 1.0
            for i in range(j + 1, size):
                a[i, j] = 0.0
            continue
        _eliminate(a, j, size, d)
    return nearly


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy")
def forward(L: np.ndarray, size: int, v: np.ndarray) -> None:
    """v ← L⁻¹ v in place."""
    for i in range(size):
        s = v[i]
        for k in range(i):
            s -= L[i, k] * v[k]
        v[i] = s / L[i, i]


@nb.njit(cache=True, nogil=True, fastmath=FAST, error_model="numpy")
def backward(L: np.ndarray, size: int, v: np.ndarray) -> None:
    """v ← L⁻ᵀ v in place."""
    for i in range(size - 1, -1, -1):
        s = v[i]
        for k in range(i + 1, size):
            s -= L[k, i] * v[k]
        v[i] = s / L[i, i]

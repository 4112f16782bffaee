"""Validation helpers shared by every public entry point.

They turn arbitrary array-likes into float64 NumPy arrays of a known shape and raise
:class:`vendemmia.errors.InputError` naming the field when the input is malformed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from vendemmia.errors import InputError

FloatArray = NDArray[np.float64]
_FLOAT64 = np.dtype(np.float64)


def is_plain_float_array(value: object) -> bool:
    """A C-contiguous, writeable float64 ndarray: the one array kind the compiled kernels
    are built for (any other kind would be compiled again on first use, for seconds)."""
    return (
        type(value) is np.ndarray
        and value.dtype is _FLOAT64  # type: ignore[union-attr]
        and value.flags.c_contiguous  # type: ignore[union-attr]
        and value.flags.writeable  # type: ignore[union-attr]
    )


@nb.njit(nb.boolean(nb.float64[:]), cache=True, nogil=True)
def all_finite(vector: FloatArray) -> bool:
    """Whether every entry of a float64 vector is finite (compiled: cheaper than NumPy's
    reductions on the short vectors of a control tick)."""
    for value in vector:
        if not np.isfinite(value):
            return False
    return True


def as_array(
    field: str,
    value: ArrayLike,
    shape: Sequence[int | None],
    *,
    allow_inf: bool = False,
) -> FloatArray:
    """Return ``value`` as a float64 array of ``shape`` (``None`` matches any length).

    Raises:
        InputError: naming ``field`` if the value is not numeric, has the wrong shape or holds
            NaN (or an infinity, unless ``allow_inf``).
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(field, f"expected numbers, got {type(value).__name__}") from exc
    if array.ndim != len(shape) or any(
        want is not None and have != want for have, want in zip(array.shape, shape, strict=True)
    ):
        wanted = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise InputError(field, f"expected shape {wanted}, got {array.shape}")
    if allow_inf:
        if np.isnan(array).any():
            raise InputError(field, "contains NaN")
    elif not np.isfinite(array).all():
        raise InputError(field, "contains NaN or Inf")
    return array


def as_vector(field: str, value: ArrayLike, size: int | None = None) -> FloatArray:
    """Return a finite float64 vector of length ``size`` (any length if ``None``)."""
    return as_array(field, value, (size,))


def as_positive(field: str, value: float) -> float:
    """Return ``value`` as a float, raising if it is not a finite number > 0."""
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(field, f"expected a number, got {type(value).__name__}") from exc
    if not np.isfinite(number) or number <= 0.0:
        raise InputError(field, f"must be finite and > 0, got {value!r}")
    return number


def as_quaternion(field: str, value: ArrayLike) -> FloatArray:
    """Return a unit quaternion (w, x, y, z), normalising it; raise if its norm is ~0."""
    quat = as_vector(field, value, 4)
    norm = float(np.linalg.norm(quat))
    if norm < 1e-9:
        raise InputError(field, "quaternion has zero norm")
    return quat / norm

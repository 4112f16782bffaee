"""The compiled control tick called through one table of buffer addresses.

:func:`~vendemmia.control.assembly.assemble_and_check` takes 40-odd arrays. Numba checks the
type of every argument of every call, which costs ≈ 8 µs a tick, more than the whole
kinematics. The controller's buffers never move, so their addresses and shapes are written
once into an int64 table (:class:`TickTable`) and :func:`run_tick` rebuilds the arrays inside
compiled code from it: one argument to check instead of forty.

Layout: entry ``k`` of the table is ``(address, rows, columns)`` of buffer ``k`` of
:data:`BUFFERS` (columns unused for 1-D buffers), followed by the scalar slots of
:data:`SCALARS`. Two 1-D buffers have a length that changes from tick to tick: the measured
joint velocities and the gaze point, absent (length 0) when not given. A buffer whose
address would change (the solver's check buffers after a reset) means a new table.

The owner keeps every buffer alive and in place for the table's lifetime.
"""

from __future__ import annotations

from collections.abc import Mapping

import numba as nb
import numpy as np
from numba import types
from numba.extending import intrinsic

from vendemmia.control.assembly import assemble_and_check
from vendemmia.errors import ConfigurationError

#: (name, dtype, ndim) of every buffer, in the order of the table.
BUFFERS: tuple[tuple[str, type, int], ...] = (
    ("q", np.float64, 1),
    ("qpos", np.float64, 1),
    ("qpos_index", np.int64, 1),
    ("jacobian_sites", np.int64, 1),
    ("jacobians", np.float64, 2),
    ("dof_index", np.int64, 1),
    ("site_xpos", np.float64, 2),
    ("site_xmat", np.float64, 2),
    ("tcp_sites", np.int64, 1),
    ("wrenches", np.float64, 2),
    ("qdot", np.float64, 1),
    ("previous_twists", np.float64, 2),
    ("hand_guided", np.int8, 1),
    ("targets", np.float64, 2),
    ("gaze_target", np.float64, 1),
    ("gains", np.float64, 2),
    ("limits", np.float64, 2),
    ("nominal", np.float64, 1),
    ("bounded", np.int8, 1),  # the posture's bool mask as 0/1 bytes
    ("posture_rows", np.int64, 1),
    ("scalars", np.float64, 1),
    ("base", np.int64, 1),
    ("kept", np.int64, 1),
    ("jacobian", np.float64, 2),
    ("q_rows", np.float64, 2),
    ("rows", np.float64, 2),
    ("row_targets", np.float64, 1),
    ("box", np.float64, 2),
    ("poses", np.float64, 2),
    ("offsets", np.int64, 1),
    ("box_lower", np.float64, 1),
    ("box_upper", np.float64, 1),
    ("guess", np.int8, 2),
    ("x_levels", np.float64, 2),
    ("norms2", np.float64, 2),
    ("qdot_command", np.float64, 1),
    ("twists", np.float64, 2),
)
#: Scalar slots after the buffers: MuJoCo's model and data addresses, the head camera's
#: site (−1: none), and the tick's results (rows of the hierarchy, levels certified).
SCALARS = ("model", "data", "head_site", "rows_out", "certified_out")
_ENTRY = {name: k for k, (name, _, _) in enumerate(BUFFERS)}
_SCALAR = {name: 3 * len(BUFFERS) + k for k, name in enumerate(SCALARS)}
QDOT_LENGTH = 3 * _ENTRY["qdot"] + 1
GAZE_LENGTH = 3 * _ENTRY["gaze_target"] + 1
PREVIOUS_TWISTS_ADDRESS = 3 * _ENTRY["previous_twists"]
ROWS_OUT = _SCALAR["rows_out"]
CERTIFIED_OUT = _SCALAR["certified_out"]


def _pointer_intrinsic(element: types.Type):  # type: ignore[no-untyped-def]
    pointer = types.CPointer(element)

    @intrinsic
    def as_pointer(typingctx, address):  # type: ignore[no-untyped-def]
        """An int64 address as a typed pointer (for ``numba.carray``)."""
        if not isinstance(address, types.Integer):
            return None

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            return builder.inttoptr(args[0], context.get_value_type(pointer))

        return pointer(types.int64), codegen

    return as_pointer


_f64 = _pointer_intrinsic(types.float64)
_i64 = _pointer_intrinsic(types.int64)
_i8 = _pointer_intrinsic(types.int8)


@nb.njit(cache=True, nogil=True, inline="always")
def _vector_f64(table: np.ndarray, k: int) -> np.ndarray:
    return nb.carray(_f64(table[3 * k]), (table[3 * k + 1],))


@nb.njit(cache=True, nogil=True, inline="always")
def _matrix_f64(table: np.ndarray, k: int) -> np.ndarray:
    return nb.carray(_f64(table[3 * k]), (table[3 * k + 1], table[3 * k + 2]))


@nb.njit(cache=True, nogil=True, inline="always")
def _vector_i64(table: np.ndarray, k: int) -> np.ndarray:
    return nb.carray(_i64(table[3 * k]), (table[3 * k + 1],))


@nb.njit(cache=True, nogil=True)
def run_tick(table: np.ndarray, regularization: float, hold_tolerance: float) -> int:
    """:func:`~vendemmia.control.assembly.assemble_and_check` on the buffers of ``table``;
    writes its two results into the table's result slots and returns the first (the rows of
    the hierarchy, or a negative error code)."""
    s = 3 * 37  # the scalar slots (3 · len(BUFFERS)); entries as numbered in BUFFERS
    m, done = assemble_and_check(
        _vector_f64(table, 0), table[s], table[s + 1], _vector_f64(table, 1),
        _vector_i64(table, 2), _vector_i64(table, 3), _matrix_f64(table, 4),
        _vector_i64(table, 5), _matrix_f64(table, 6), _matrix_f64(table, 7),
        _vector_i64(table, 8), table[s + 2], _matrix_f64(table, 9), _vector_f64(table, 10),
        _matrix_f64(table, 11), nb.carray(_i8(table[36]), (table[37],)),
        _matrix_f64(table, 13), _vector_f64(table, 14), _matrix_f64(table, 15),
        _matrix_f64(table, 16), _vector_f64(table, 17),
        nb.carray(_i8(table[54]), (table[55],)), _vector_i64(table, 19),
        _vector_f64(table, 20), _vector_i64(table, 21), _vector_i64(table, 22),
        _matrix_f64(table, 23), _matrix_f64(table, 24), _matrix_f64(table, 25),
        _vector_f64(table, 26), _matrix_f64(table, 27), _matrix_f64(table, 28),
        _vector_i64(table, 29), _vector_f64(table, 30), _vector_f64(table, 31),
        regularization, hold_tolerance,
        nb.carray(_i8(table[96]), (table[97], table[98])), _matrix_f64(table, 33),
        _matrix_f64(table, 34), _vector_f64(table, 35), _matrix_f64(table, 36),
    )
    table[s + 3] = m
    table[s + 4] = done
    return m


class TickTable:
    """The int64 table of :func:`run_tick` for a set of buffers (see the module docstring).

    Args:
        buffers: every name of :data:`BUFFERS` to a C-contiguous array of its dtype and
            number of dimensions.
        model, data: the addresses of the MuJoCo model and data the kinematics uses.
        head_site: the head camera's site id, −1 for none.

    Raises:
        ConfigurationError: a buffer is missing or of the wrong kind.
    """

    def __init__(self, buffers: Mapping[str, np.ndarray], model: int, data: int,
                 head_site: int) -> None:
        table = np.zeros(3 * len(BUFFERS) + len(SCALARS), dtype=np.int64)
        kept = []
        for k, (name, dtype, ndim) in enumerate(BUFFERS):
            array = buffers.get(name)
            if (
                not isinstance(array, np.ndarray) or array.dtype != dtype
                or array.ndim != ndim or not array.flags.c_contiguous
            ):
                raise ConfigurationError(
                    f"tick table: buffer {name!r} must be a C-contiguous {ndim}-D "
                    f"{np.dtype(dtype).name} array"
                )
            table[3 * k] = array.ctypes.data
            table[3 * k + 1] = array.shape[0]
            table[3 * k + 2] = array.shape[1] if ndim == 2 else 0
            kept.append(array)
        table[_SCALAR["model"]] = model
        table[_SCALAR["data"]] = data
        table[_SCALAR["head_site"]] = head_site
        self.table = table
        self._buffers = tuple(kept)  # alive and in place as long as the table

    def buffer(self, name: str) -> np.ndarray:
        """The buffer ``name`` the table points to."""
        return self._buffers[_ENTRY[name]]


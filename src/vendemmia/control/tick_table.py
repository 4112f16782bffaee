"""The compiled control tick called through one table of buffer addresses.

:func:`~vendemmia.control.assembly.assemble_and_check` takes 40-odd arrays. Numba checks the
type of every argument of every call, which costs ≈ 8 µs a tick, more than the whole
kinematics. The controller's buffers never move, so their addresses and shapes are written
once into an int64 table (:class:`TickTable`) and :func:`run_tick` rebuilds the arrays inside
compiled code from it: one argument to check instead of forty.

Layout: entry ``k`` of the table is ``(address, rows, columns)`` of buffer ``k`` of
:data:`BUFFERS` (columns unused for 1-D buffers), followed by the scalar slots of
:data:`SCALARS`. Two 1-D buffers have a length that changes from tick to tick: the measured
joint velocities and the gaze point, absent (length 0) when not given (:meth:`TickTable.
set_length`); one entry, the previous TCP twists, points at one of two buffers
(:meth:`TickTable.use`). A buffer that would move (the solver's check buffers after a
reset) means a new table.

A :class:`TickTable` keeps alive every buffer it points to, and the MuJoCo model and data
whose addresses it holds. The owner must not resize them; a copy of the owner would point at
the original's buffers, so the controller refuses to be copied.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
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
#: site (−1: none), and the tick's second result (levels certified).
SCALARS = ("model", "data", "head_site", "certified_out")
_ENTRY = {name: k for k, (name, _, _) in enumerate(BUFFERS)}
_SCALAR = {name: 3 * len(BUFFERS) + k for k, name in enumerate(SCALARS)}
CERTIFIED_OUT = _SCALAR["certified_out"]
_S = 3 * len(BUFFERS)  # where run_tick finds the scalar slots (a compile-time constant)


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


@nb.njit(cache=True, nogil=True, inline="always")
def _vector_i8(table: np.ndarray, k: int) -> np.ndarray:
    return nb.carray(_i8(table[3 * k]), (table[3 * k + 1],))


@nb.njit(cache=True, nogil=True, inline="always")
def _matrix_i8(table: np.ndarray, k: int) -> np.ndarray:
    return nb.carray(_i8(table[3 * k]), (table[3 * k + 1], table[3 * k + 2]))


@nb.njit(cache=True, nogil=True)
def run_tick(table: np.ndarray, regularization: float, hold_tolerance: float) -> int:
    """:func:`~vendemmia.control.assembly.assemble_and_check` on the buffers of ``table``:
    returns its first result (the rows of the hierarchy, or a negative error code) and writes
    the second (the levels certified) into the table's ``certified_out`` slot."""
    s = _S  # the scalar slots; the buffers as numbered in BUFFERS
    m, done = assemble_and_check(
        _vector_f64(table, 0), table[s], table[s + 1], _vector_f64(table, 1),
        _vector_i64(table, 2), _vector_i64(table, 3), _matrix_f64(table, 4),
        _vector_i64(table, 5), _matrix_f64(table, 6), _matrix_f64(table, 7),
        _vector_i64(table, 8), table[s + 2], _matrix_f64(table, 9), _vector_f64(table, 10),
        _matrix_f64(table, 11), _vector_i8(table, 12), _matrix_f64(table, 13),
        _vector_f64(table, 14), _matrix_f64(table, 15), _matrix_f64(table, 16),
        _vector_f64(table, 17), _vector_i8(table, 18), _vector_i64(table, 19),
        _vector_f64(table, 20), _vector_i64(table, 21), _vector_i64(table, 22),
        _matrix_f64(table, 23), _matrix_f64(table, 24), _matrix_f64(table, 25),
        _vector_f64(table, 26), _matrix_f64(table, 27), _matrix_f64(table, 28),
        _vector_i64(table, 29), _vector_f64(table, 30), _vector_f64(table, 31),
        regularization, hold_tolerance, _matrix_i8(table, 32), _matrix_f64(table, 33),
        _matrix_f64(table, 34), _vector_f64(table, 35), _matrix_f64(table, 36),
    )
    table[s + 3] = done
    return m


class TickTable:
    """The int64 table of :func:`run_tick` for a set of buffers (see the module docstring).

    Args:
        buffers: every name of :data:`BUFFERS` to a C-contiguous array of its dtype and
            number of dimensions, or to a tuple of such arrays of the same shape that the
            entry may point to in turn (the first at the start, see :meth:`use`).
        model, data: the MuJoCo model and data the kinematics uses (kept alive here).
        head_site: the head camera's site id, −1 for none.

    Raises:
        ConfigurationError: a buffer is missing or of the wrong kind.
    """

    def __init__(self, buffers: Mapping[str, np.ndarray | tuple[np.ndarray, ...]],
                 model: mujoco.MjModel, data: mujoco.MjData, head_site: int) -> None:
        table = np.zeros(3 * len(BUFFERS) + len(SCALARS), dtype=np.int64)
        choices: list[tuple[np.ndarray, ...]] = []
        for k, (name, dtype, ndim) in enumerate(BUFFERS):
            given = buffers.get(name)
            arrays = given if isinstance(given, tuple) else (given,)
            for array in arrays:
                if (
                    not isinstance(array, np.ndarray) or array.dtype != dtype
                    or array.ndim != ndim or not array.flags.c_contiguous
                    or not array.flags.writeable or array.shape != arrays[0].shape
                ):
                    raise ConfigurationError(
                        f"tick table: buffer {name!r} must be a writeable C-contiguous "
                        f"{ndim}-D {np.dtype(dtype).name} array (of one shape)"
                    )
            table[3 * k] = arrays[0].ctypes.data
            table[3 * k + 1] = arrays[0].shape[0]
            table[3 * k + 2] = arrays[0].shape[1] if ndim == 2 else 0
            choices.append(tuple(arrays))
        table[_SCALAR["model"]] = int(model._address)
        table[_SCALAR["data"]] = int(data._address)
        table[_SCALAR["head_site"]] = head_site
        self.table = table
        self._choices = tuple(choices)  # alive as long as the table
        self._addresses = tuple(tuple(a.ctypes.data for a in c) for c in choices)
        self._mujoco = (model, data)

    def buffer(self, name: str, choice: int = 0) -> np.ndarray:
        """The buffer ``name`` (its ``choice``-th array when it has several)."""
        return self._choices[_ENTRY[name]][choice]

    def use(self, name: str, choice: int) -> None:
        """Point entry ``name`` at its ``choice``-th array."""
        k = _ENTRY[name]
        self.table[3 * k] = self._addresses[k][choice]

    def set_length(self, name: str, length: int) -> None:
        """Give the 1-D entry ``name`` the length ``length`` (0: absent; at most its own)."""
        k = _ENTRY[name]
        if BUFFERS[k][2] != 1 or not 0 <= length <= self._choices[k][0].shape[0]:
            raise ConfigurationError(f"tick table: {name!r} cannot have length {length}")
        self.table[3 * k + 1] = length

"""Arrays handed to compiled code through one table of their addresses.

Numba checks the type of every argument of every call: ≈ 0.2 µs an array, more than the work
of a small kernel called at 500 Hz. Buffers that never move can instead be described once, in
an int64 table, and rebuilt inside the compiled code with :func:`numba.carray`: one argument
to check, whatever the number of arrays.

Layout: entry ``k`` is ``(address, rows, columns)`` of buffer ``k`` of the table's layout
(columns 0 for a 1-D buffer), followed by the table's named integer scalars. The compiled side
reads buffer ``k`` with :func:`vector_f64`, :func:`matrix_f64`, … (``k`` fixed by the layout's
order) and scalar ``j`` at ``table[3 * len(layout) + j]``.

An :class:`AddressTable` keeps alive every array it points to (and any other object given to
it, e.g. the MuJoCo model and data whose addresses are scalars). Its owner must not resize or
replace those arrays; a copy would point at the original's buffers, so tables and their
owners refuse to be copied (:class:`HoldsAddresses`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numba as nb
import numpy as np
from numba import types
from numba.extending import intrinsic

from vendemmia.errors import ConfigurationError

#: One buffer of a layout: (name, dtype, number of dimensions, 1 or 2).
BufferSpec = tuple[str, type, int]


def pointer_intrinsic(element: types.Type):  # type: ignore[no-untyped-def]
    """A compiled function turning an int64 address into a pointer to ``element`` s."""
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


_f64 = pointer_intrinsic(types.float64)
_i64 = pointer_intrinsic(types.int64)
_i32 = pointer_intrinsic(types.int32)
_i8 = pointer_intrinsic(types.int8)


@nb.njit(cache=True, nogil=True, inline="always")
def vector_f64(table: np.ndarray, k: int) -> np.ndarray:
    """Buffer ``k`` of ``table``, a float64 vector."""
    return nb.carray(_f64(table[3 * k]), (table[3 * k + 1],))


@nb.njit(cache=True, nogil=True, inline="always")
def matrix_f64(table: np.ndarray, k: int) -> np.ndarray:
    """Buffer ``k`` of ``table``, a float64 matrix."""
    return nb.carray(_f64(table[3 * k]), (table[3 * k + 1], table[3 * k + 2]))


@nb.njit(cache=True, nogil=True, inline="always")
def vector_i64(table: np.ndarray, k: int) -> np.ndarray:
    """Buffer ``k`` of ``table``, an int64 vector."""
    return nb.carray(_i64(table[3 * k]), (table[3 * k + 1],))


@nb.njit(cache=True, nogil=True, inline="always")
def vector_i32(table: np.ndarray, k: int) -> np.ndarray:
    """Buffer ``k`` of ``table``, an int32 vector."""
    return nb.carray(_i32(table[3 * k]), (table[3 * k + 1],))


@nb.njit(cache=True, nogil=True, inline="always")
def vector_i8(table: np.ndarray, k: int) -> np.ndarray:
    """Buffer ``k`` of ``table``, an int8 vector."""
    return nb.carray(_i8(table[3 * k]), (table[3 * k + 1],))


@nb.njit(cache=True, nogil=True, inline="always")
def matrix_i8(table: np.ndarray, k: int) -> np.ndarray:
    """Buffer ``k`` of ``table``, an int8 matrix."""
    return nb.carray(_i8(table[3 * k]), (table[3 * k + 1], table[3 * k + 2]))


class HoldsAddresses:
    """Base of objects whose compiled code holds raw addresses of their own buffers (an
    MjData, arrays): a copy would keep the original's addresses and write into it, so they
    refuse to be copied or pickled; build a new one instead."""

    def __copy__(self) -> None:
        raise TypeError(f"a {type(self).__name__} cannot be copied: build a new one")

    def __deepcopy__(self, memo: object) -> None:
        raise TypeError(f"a {type(self).__name__} cannot be copied: build a new one")

    def __reduce_ex__(self, protocol: object) -> None:  # type: ignore[override]
        raise TypeError(f"a {type(self).__name__} cannot be pickled: build a new one")


class AddressTable(HoldsAddresses):
    """The int64 table of a set of buffers (see the module docstring).

    Args:
        what: the table's name, for error messages.
        layout: every buffer, in the order the compiled code reads them.
        buffers: every name of ``layout`` to a writeable C-contiguous array of its dtype and
            number of dimensions, or to a tuple of such arrays of one shape that the entry
            may point to in turn (the first at the start, see :meth:`use`).
        scalars: the names of the integer slots after the buffers, in order.
        keep_alive: objects the scalars point into (kept as long as the table).

    Raises:
        ConfigurationError: a buffer is missing or of the wrong kind.
    """

    def __init__(self, what: str, layout: Sequence[BufferSpec],
                 buffers: Mapping[str, np.ndarray | tuple[np.ndarray, ...]],
                 scalars: Sequence[str] = (), keep_alive: tuple[object, ...] = ()) -> None:
        self.what = what
        self.layout = tuple(layout)
        table = np.zeros(3 * len(self.layout) + len(scalars), dtype=np.int64)
        choices: list[tuple[np.ndarray, ...]] = []
        for k, (name, dtype, ndim) in enumerate(self.layout):
            given = buffers.get(name)
            arrays = given if isinstance(given, tuple) else (given,)
            for array in arrays:
                if (
                    not isinstance(array, np.ndarray) or array.dtype != dtype
                    or array.ndim != ndim or not array.flags.c_contiguous
                    or not array.flags.writeable or array.shape != arrays[0].shape
                ):
                    raise ConfigurationError(
                        f"{what}: buffer {name!r} must be a writeable C-contiguous "
                        f"{ndim}-D {np.dtype(dtype).name} array (of one shape)"
                    )
            table[3 * k] = arrays[0].ctypes.data
            table[3 * k + 1] = arrays[0].shape[0]
            table[3 * k + 2] = arrays[0].shape[1] if ndim == 2 else 0
            choices.append(tuple(arrays))
        self.table = table
        self._entry = {name: k for k, (name, _, _) in enumerate(self.layout)}
        self._scalar = {name: 3 * len(self.layout) + j for j, name in enumerate(scalars)}
        self._choices = tuple(choices)  # alive as long as the table
        self._addresses = tuple(tuple(a.ctypes.data for a in c) for c in choices)
        self._keep_alive = keep_alive

    def address_slot(self, name: str) -> int:
        """The index in :attr:`table` of the address of entry ``name`` (its length follows):
        for a caller that rewrites them every call (:meth:`use` and :meth:`set_length` check
        their arguments)."""
        return 3 * self._entry[name]

    def addresses(self, name: str) -> tuple[int, ...]:
        """The addresses of the arrays entry ``name`` may point to (see :meth:`use`)."""
        return self._addresses[self._entry[name]]

    def scalar_slot(self, name: str) -> int:
        """The index in :attr:`table` of the scalar ``name``."""
        return self._scalar[name]

    def set_scalar(self, name: str, value: int) -> None:
        """Write the integer ``value`` into the scalar slot ``name``."""
        self.table[self._scalar[name]] = value

    def buffer(self, name: str, choice: int = 0) -> np.ndarray:
        """The buffer ``name`` (its ``choice``-th array when it has several)."""
        return self._choices[self._entry[name]][choice]

    def use(self, name: str, choice: int) -> None:
        """Point entry ``name`` at its ``choice``-th array."""
        k = self._entry[name]
        self.table[3 * k] = self._addresses[k][choice]

    def set_length(self, name: str, length: int) -> None:
        """Give the 1-D entry ``name`` the length ``length`` (0: absent; at most its own)."""
        k = self._entry[name]
        if self.layout[k][2] != 1 or not 0 <= length <= self._choices[k][0].shape[0]:
            raise ConfigurationError(f"{self.what}: {name!r} cannot have length {length}")
        self.table[3 * k + 1] = length

"""The compiled tick's buffers, declared once and looked up by name.

:data:`BUFFERS` is the one list of the tick's buffers (name, dtype, number of dimensions).
From it come

* the table (:class:`TickTable`): the buffers' addresses and shapes in one int64 array, so
  that a call hands compiled code one argument instead of forty: Numba checks the type of
  every argument of every call, 3.7 µs for 38 arrays against 0.3 µs for the table (measured
  by calling a compiled function both ways; see docs/performance.md);
* the unpacking inside compiled code: ``buffer(table, "q")`` is resolved when the kernel is
  compiled to the array of the buffer called ``q`` (its entry, dtype and dimensions looked up
  in :data:`BUFFERS`); an unknown name fails the compilation with that name;
* the checks: :class:`TickTable` refuses a missing buffer, or one of the wrong dtype,
  dimensions or layout, by name.

Two 1-D entries have a length that changes from tick to tick: the measured joint velocities
and the gaze point, absent (length 0) when not given (:meth:`TickTable.set_length`); one
entry, the previous TCP twists, points at one of two buffers (:meth:`TickTable.use`). The
table keeps alive every buffer it points to, and the MuJoCo model and data whose addresses it
holds; it refuses to be copied (a copy would point at the original's buffers).
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np
from numba import types
from numba.core.errors import TypingError
from numba.extending import overload

from vendemmia.address_table import (
    AddressTable,
    matrix_f64,
    matrix_i8,
    vector_f64,
    vector_i8,
    vector_i64,
)

__all__ = ["BUFFERS", "SCALARS", "TickTable", "buffer", "scalar_slot"]

#: (name, dtype, ndim) of every buffer of the tick (see the module docstring).
BUFFERS: tuple[tuple[str, type, int], ...] = (
    # Readings and inputs
    ("q", np.float64, 1),
    ("qdot", np.float64, 1),
    ("wrenches", np.float64, 2),
    ("previous_twists", np.float64, 2),
    ("hand_guided", np.int8, 1),
    ("targets", np.float64, 2),
    ("gaze_target", np.float64, 1),
    # MuJoCo's data, as the kinematics sees it
    ("qpos", np.float64, 1),
    ("qpos_index", np.int64, 1),
    ("jacobian_sites", np.int64, 1),
    ("jacobians", np.float64, 2),
    ("dof_index", np.int64, 1),
    ("site_xpos", np.float64, 2),
    ("site_xmat", np.float64, 2),
    ("tcp_sites", np.int64, 1),
    # Constants of the tasks
    ("gains", np.float64, 2),
    ("limits", np.float64, 2),
    ("nominal", np.float64, 1),
    ("pulled", np.int8, 1),  # the joints the posture pulls, as 0/1 bytes
    ("posture_rows", np.int64, 1),
    ("scalars", np.float64, 1),
    ("base", np.int64, 1),
    ("kept", np.int64, 1),
    # The hierarchy, assembled
    ("jacobian", np.float64, 2),
    ("q_rows", np.float64, 2),
    ("rows", np.float64, 2),
    ("row_targets", np.float64, 1),
    ("box", np.float64, 2),
    ("offsets", np.int64, 1),
    # The solver's active-set check (vendemmia.hqp.compiled_check)
    ("box_lower", np.float64, 1),
    ("box_upper", np.float64, 1),
    ("guess", np.int8, 2),
    ("x_levels", np.float64, 2),
    ("norms2", np.float64, 2),
    # Results
    ("qdot_command", np.float64, 1),
    ("twists", np.float64, 2),
    ("poses", np.float64, 2),
    ("relaxation", np.float64, 1),
)
#: Integer slots after the buffers: MuJoCo's model and data addresses, the head camera's
#: site (−1: none), and the tick's second result (levels certified).
SCALARS = ("model", "data", "head_site", "certified_out")

_ENTRY = {name: (k, np.dtype(dtype), ndim) for k, (name, dtype, ndim) in enumerate(BUFFERS)}
_SLOT = {name: 3 * len(BUFFERS) + j for j, name in enumerate(SCALARS)}
_READERS = {
    (np.dtype(np.float64), 1): vector_f64,
    (np.dtype(np.float64), 2): matrix_f64,
    (np.dtype(np.int64), 1): vector_i64,
    (np.dtype(np.int8), 1): vector_i8,
    (np.dtype(np.int8), 2): matrix_i8,
}


def buffer(table: np.ndarray, name: str) -> np.ndarray:
    """The buffer called ``name`` (a string constant) of a tick table, in compiled code."""
    raise NotImplementedError("buffer() runs in compiled code only")


def scalar_slot(name: str) -> int:
    """The index in a tick table of the scalar called ``name``, in compiled code."""
    raise NotImplementedError("scalar_slot() runs in compiled code only")


def _literal_name(name: types.Type, known: Mapping[str, object], what: str) -> str | None:
    if not isinstance(name, types.StringLiteral):
        return None
    if name.literal_value not in known:
        raise TypingError(f"the tick table has no {what} named {name.literal_value!r}")
    return str(name.literal_value)


@overload(buffer, prefer_literal=True, inline="always")
def _buffer(table, name):  # type: ignore[no-untyped-def]  # (Numba types, unannotated:
    # the implementation must have the same signature)
    found = _literal_name(name, _ENTRY, "buffer")
    if found is None:
        return None
    k, dtype, ndim = _ENTRY[found]
    read = _READERS[(dtype, ndim)]

    def implementation(table, name):  # type: ignore[no-untyped-def]
        return read(table, k)

    return implementation


@overload(scalar_slot, prefer_literal=True, inline="always")
def _scalar_slot(name):  # type: ignore[no-untyped-def]
    found = _literal_name(name, _SLOT, "scalar")
    if found is None:
        return None
    slot = _SLOT[found]

    def implementation(name):  # type: ignore[no-untyped-def]
        return slot

    return implementation


class TickTable(AddressTable):
    """The int64 table of the compiled tick for a set of buffers (module docstring).

    Args:
        buffers: every name of :data:`BUFFERS` to a C-contiguous array of its dtype and
            number of dimensions, or to a tuple of such arrays of the same shape that the
            entry may point to in turn (the first at the start, see :meth:`use`).
        model, data: the MuJoCo model and data the kinematics uses (kept alive here).
        head_site: the head camera's site id, −1 for none.

    Raises:
        ConfigurationError: a buffer is missing or of the wrong kind (named).
    """

    def __init__(self, buffers: Mapping[str, np.ndarray | tuple[np.ndarray, ...]],
                 model: mujoco.MjModel, data: mujoco.MjData, head_site: int) -> None:
        super().__init__("tick table", BUFFERS, buffers, SCALARS, keep_alive=(model, data))
        self.set_scalar("model", int(model._address))
        self.set_scalar("data", int(data._address))
        self.set_scalar("head_site", head_site)

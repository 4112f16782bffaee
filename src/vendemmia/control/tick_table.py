"""The compiled control tick called through one table of buffer addresses.

:func:`~vendemmia.control.assembly.assemble_and_check` takes 40-odd arrays; checking their
types costs ≈ 8 µs a call, more than the whole kinematics. The controller's buffers never
move, so they are described once in an :class:`~vendemmia.address_table.AddressTable`
(:class:`TickTable`, buffers in the order of :data:`BUFFERS`, then the slots of
:data:`SCALARS`) and :func:`run_tick` rebuilds the arrays inside compiled code from it.

Two 1-D buffers have a length that changes from tick to tick: the measured joint velocities
and the gaze point, absent (length 0) when not given (:meth:`TickTable.set_length`); one
entry, the previous TCP twists, points at one of two buffers (:meth:`TickTable.use`). A
buffer that would move (the solver's check buffers after a reset) means a new table. The
table keeps alive every buffer it points to, and the MuJoCo model and data whose addresses it
holds; a copy of the controller would point at the original's buffers, so it refuses to be
copied.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numba as nb
import numpy as np

from vendemmia.address_table import (
    AddressTable,
    matrix_f64,
    matrix_i8,
    vector_f64,
    vector_i8,
    vector_i64,
)
from vendemmia.control.assembly import assemble_and_check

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
    ("relaxation", np.float64, 1),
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
_S = 3 * len(BUFFERS)  # where run_tick finds the scalar slots (a compile-time constant)
CERTIFIED_OUT = _S + SCALARS.index("certified_out")


@nb.njit(cache=True, nogil=True)
def run_tick(table: np.ndarray, regularization: float, hold_tolerance: float) -> int:
    """:func:`~vendemmia.control.assembly.assemble_and_check` on the buffers of ``table``:
    returns its first result (the rows of the hierarchy, or a negative error code) and writes
    the second (the levels certified) into the table's ``certified_out`` slot."""
    s = _S  # the scalar slots; the buffers as numbered in BUFFERS
    m, done = assemble_and_check(
        vector_f64(table, 0), table[s], table[s + 1], vector_f64(table, 1),
        vector_i64(table, 2), vector_i64(table, 3), matrix_f64(table, 4),
        vector_i64(table, 5), matrix_f64(table, 6), matrix_f64(table, 7),
        vector_i64(table, 8), table[s + 2], matrix_f64(table, 9), vector_f64(table, 10),
        matrix_f64(table, 11), vector_i8(table, 12), matrix_f64(table, 13),
        vector_f64(table, 14), matrix_f64(table, 15), matrix_f64(table, 16),
        vector_f64(table, 17), vector_i8(table, 18), vector_i64(table, 19),
        vector_f64(table, 20), vector_i64(table, 21), vector_i64(table, 22),
        matrix_f64(table, 23), matrix_f64(table, 24), matrix_f64(table, 25),
        vector_f64(table, 26), matrix_f64(table, 27), matrix_f64(table, 28),
        vector_f64(table, 29), vector_i64(table, 30), vector_f64(table, 31),
        vector_f64(table, 32), regularization, hold_tolerance, matrix_i8(table, 33),
        matrix_f64(table, 34), matrix_f64(table, 35), vector_f64(table, 36),
        matrix_f64(table, 37),
    )
    table[s + 3] = done
    return m


class TickTable(AddressTable):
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
        super().__init__("tick table", BUFFERS, buffers, SCALARS, keep_alive=(model, data))
        self.set_scalar("model", int(model._address))
        self.set_scalar("data", int(data._address))
        self.set_scalar("head_site", head_site)

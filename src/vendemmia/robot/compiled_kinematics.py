"""MuJoCo's forward kinematics called from compiled (Numba) code, for the control tick.

The Python bindings cost about a microsecond per call on these machines, and a tick makes
five (``mj_kinematics``, ``mj_comPos``, one ``mj_jacSite`` per site). This module binds the
same three functions of MuJoCo's C library as external functions that Numba calls directly,
so that a compiled kernel can run the kinematics itself. It is the same computation as
:class:`vendemmia.robot.Kinematics` on the same ``MjModel``/``MjData`` (addressed by the
bindings' ``_address``), and that class stays the way to use it from Python.
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding as llvm
import mujoco
import numba as nb
import numpy as np

from vendemmia.errors import ConfigurationError
from vendemmia.validation import FloatArray

__all__ = ["forward_into"]


def _library_path() -> str:
    folder = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(folder, f"libmujoco.so.{mujoco.__version__}")))
    found += sorted(glob.glob(os.path.join(folder, "libmujoco.so*")))
    if not found:  # pragma: no cover - the wheel ships it
        raise ConfigurationError(f"mujoco: no libmujoco.so next to {mujoco.__file__}")
    return found[0]


# Resolved by symbol name when the compiled code is linked, so that it can be cached on
# disk (a ctypes function pointer would be baked in as an address). Pointers travel as
# integers: an MjModel*/MjData* is the bindings' ``_address``, an array's its data pointer.
llvm.load_library_permanently(_library_path())
_mj_kinematics = nb.types.ExternalFunction(
    "mj_kinematics", nb.types.void(nb.types.intp, nb.types.intp)
)
_mj_com_pos = nb.types.ExternalFunction("mj_comPos", nb.types.void(nb.types.intp, nb.types.intp))
_mj_jac_site = nb.types.ExternalFunction(
    "mj_jacSite",
    nb.types.void(nb.types.intp, nb.types.intp, nb.types.uintp, nb.types.uintp, nb.types.int32),
)


@nb.njit(cache=True, nogil=True)
def forward_into(
    model: int,
    data: int,
    qpos: FloatArray,
    q: FloatArray,
    qpos_index: np.ndarray,
    sites: np.ndarray,
    jacobians: FloatArray,
) -> None:
    """Set the controlled joints to ``q``, run MuJoCo's kinematics and write the Jacobians
    of ``sites`` into ``jacobians``.

    Args:
        model, data: the ``_address`` of an ``MjModel`` and of an ``MjData`` of it.
        qpos: that ``MjData``'s ``qpos`` array; ``q`` (n,) goes to ``qpos[qpos_index]``.
        sites: site ids; ``jacobians`` (6·len(sites), nv), C-contiguous, gets per site the
            rows [linear (3); angular (3)] of ``mj_jacSite``, world frame, over all dofs.
    """
    for i in range(qpos_index.shape[0]):
        qpos[qpos_index[i]] = q[i]
    _mj_kinematics(model, data)
    _mj_com_pos(model, data)
    for k in range(sites.shape[0]):
        _mj_jac_site(
            model, data, jacobians[6 * k].ctypes.data, jacobians[6 * k + 3].ctypes.data,
            sites[k],
        )

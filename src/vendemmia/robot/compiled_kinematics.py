"""MuJoCo's forward kinematics called from compiled (Numba) code, for the control tick.

The Python bindings cost about a microsecond per call on these machines, and a tick makes
five (``mj_kinematics``, ``mj_comPos``, one ``mj_jacSite`` per site). This module binds the
same three functions of MuJoCo's C library as external functions that Numba calls directly,
so that a compiled kernel can run the kinematics itself. It is the same computation as
:class:`vendemmia.robot.Kinematics` on the same ``MjModel``/``MjData`` (addressed by the
bindings' ``_address``), and that class stays the way to use it from Python.

Importing this module loads the library (:func:`library_path`: Linux and macOS wheels, and
Windows'); where it is not found the import raises :class:`~vendemmia.ConfigurationError`
and the controller runs its reference engine instead.
"""

from __future__ import annotations

import glob
import os
import sys

import llvmlite.binding as llvm
import mujoco
import numba as nb
import numpy as np

from vendemmia.errors import ConfigurationError
from vendemmia.validation import FloatArray

__all__ = ["forward_into", "library_path"]


#: MuJoCo's C library as the Python wheels ship it, per platform (the versioned name first).
_LIBRARY_PATTERNS = {
    "linux": ("libmujoco.so.{version}", "libmujoco.so*"),
    "darwin": ("libmujoco.{version}.dylib", "libmujoco*.dylib"),
    "win32": ("mujoco.dll",),
}


def library_path(folder: str | None = None, platform: str = sys.platform) -> str:
    """MuJoCo's C library next to the ``mujoco`` package (or in ``folder``).

    Raises:
        ConfigurationError: none found (another platform, or a build without it).
    """
    folder = folder if folder is not None else os.path.dirname(mujoco.__file__)
    patterns = _LIBRARY_PATTERNS.get(platform, ())
    for pattern in patterns:
        found = sorted(glob.glob(os.path.join(folder, pattern.format(version=mujoco.__version__))))
        if found:
            return found[0]
    raise ConfigurationError(f"mujoco: no C library ({', '.join(patterns) or 'unknown platform'})"
                             f" in {folder}")


# Resolved by symbol name when the compiled code is linked, so that it can be cached on
# disk (a ctypes function pointer would be baked in as an address). Pointers travel as
# integers: an MjModel*/MjData* is the bindings' ``_address``, an array's its data pointer.
llvm.load_library_permanently(library_path())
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

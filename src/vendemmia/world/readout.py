"""The world's state read out of MuJoCo's data after a step, in one compiled pass.

What a :class:`~vendemmia.world.state.WorldState` carries that comes from ``MjData`` is read
by :func:`read_state` into one fresh float64 block, laid out as :class:`StateBlock` says:

    q (21) | q̇ (21) | wrist readings (arms × 6: force, torque; sensor frame, bias and noise
    added) | wrist sensor poses (arms × 16: 4×4, row-major, sensor → world) | tool openings
    (arms × 2: gripper, scissors; 0 open, 1 closed; the gripper's is its least-closed
    finger's: a finger held off by something between the jaws holds the gripper open)

The same pass compares MuJoCo's counts of NaN/Inf/huge values in qpos, q̇ and qacc with the
last ones seen (MuJoCo checks the state every step), and moves on to the next row of the
wrist sensors' noise block. The arrays it reads are described once in an
:class:`~vendemmia.address_table.AddressTable` (:class:`Readout`): one argument per call
instead of fifteen.
"""

from __future__ import annotations

import ctypes
from typing import NamedTuple

import mujoco
import numba as nb
import numpy as np

from vendemmia.address_table import (
    AddressTable,
    matrix_f64,
    vector_f64,
    vector_i32,
    vector_i64,
)
from vendemmia.errors import ConfigurationError
from vendemmia.world.wrist_sensor import WristSensors

#: (name, dtype, ndim) of every buffer the readout reads, in the order of its table.
BUFFERS = (
    ("qpos", np.float64, 1),
    ("qvel", np.float64, 1),
    ("qpos_index", np.int64, 1),  # the robot's joints in qpos
    ("dof_index", np.int64, 1),  # the robot's joints in qvel
    ("sensordata", np.float64, 1),
    ("sensor_index", np.int64, 1),  # [force; torque] per arm in sensordata
    ("bias", np.float64, 1),
    ("noise", np.float64, 2),  # a block of noise samples, one row per reading
    ("site_xpos", np.float64, 2),
    ("site_xmat", np.float64, 2),
    ("sensor_sites", np.int64, 1),
    ("tool_qpos_index", np.int64, 1),  # per tool, two joints: the fingers, the scissors twice
    ("tool_closed", np.float64, 1),  # the closed position of each
    ("warnings", np.int32, 1),  # MjData.warning as (lastinfo, number) pairs
    ("bad_state_seen", np.int32, 1),  # the last counts of the three bad-state warnings
)
#: Integer slots after the buffers: the first bad-state warning's index, the noise row of the
#: next reading, and whether readings carry noise (0/1).
SCALARS = ("bad_state_first", "noise_row", "noisy")
_S = 3 * len(BUFFERS)

DIVERGED = 1
"""Bit of :func:`read_state`'s result: a bad-state warning was counted since the last call."""
NOISE_USED_UP = 2
"""Bit of :func:`read_state`'s result: the noise block is used up (refill it)."""


class StateBlock(NamedTuple):
    """Where each part lies in the block :func:`read_state` fills (Python slices)."""

    q: slice
    qdot: slice
    wrenches: slice
    poses: slice
    tools: slice
    size: int

    @classmethod
    def for_sizes(cls, joints: int, arms: int) -> StateBlock:
        """The layout for ``joints`` robot joints and ``arms`` wrists."""
        ends = np.cumsum([joints, joints, 6 * arms, 16 * arms, 2 * arms]).tolist()
        starts = [0, *ends[:-1]]
        return cls(*(slice(a, b) for a, b in zip(starts, ends, strict=True)), ends[-1])


@nb.njit(cache=True, nogil=True)
def read_state(table: np.ndarray, out: np.ndarray) -> int:
    """Fill ``out`` (see the module docstring) from the buffers of ``table``; returns the
    bits :data:`DIVERGED` and :data:`NOISE_USED_UP`."""
    s = _S
    qpos = vector_f64(table, 0)
    qvel = vector_f64(table, 1)
    qpos_index = vector_i64(table, 2)
    dof_index = vector_i64(table, 3)
    sensordata = vector_f64(table, 4)
    sensor_index = vector_i64(table, 5)
    bias = vector_f64(table, 6)
    noise = matrix_f64(table, 7)
    site_xpos = matrix_f64(table, 8)
    site_xmat = matrix_f64(table, 9)
    sites = vector_i64(table, 10)
    tool_index = vector_i64(table, 11)
    tool_closed = vector_f64(table, 12)
    warnings = vector_i32(table, 13)
    seen = vector_i32(table, 14)

    n = qpos_index.shape[0]
    for i in range(n):
        out[i] = qpos[qpos_index[i]]
        out[n + i] = qvel[dof_index[i]]
    k = 2 * n
    row = table[s + 1]
    for i in range(sensor_index.shape[0]):
        out[k + i] = sensordata[sensor_index[i]] + bias[i] + noise[row, i]
    k += sensor_index.shape[0]
    for a in range(sites.shape[0]):
        site = sites[a]
        for r in range(3):
            for c in range(3):
                out[k + 4 * r + c] = site_xmat[site, 3 * r + c]
            out[k + 4 * r + 3] = site_xpos[site, r]
            out[k + 12 + r] = 0.0
        out[k + 15] = 1.0
        k += 16
    for i in range(tool_closed.shape[0]):
        out[k + i] = min(qpos[tool_index[2 * i]], qpos[tool_index[2 * i + 1]]) / tool_closed[i]

    flags = 0
    first = table[s]
    for w in range(seen.shape[0]):
        count = warnings[2 * (first + w) + 1]
        if count != seen[w]:
            seen[w] = count
            flags |= DIVERGED
    if table[s + 2]:
        row += 1
        if row >= noise.shape[0]:
            row = 0
            flags |= NOISE_USED_UP
        table[s + 1] = row
    return flags


class Readout(AddressTable):
    """The table of :func:`read_state` for one ``(model, data)`` pair.

    Args:
        model, data: the world's MuJoCo model and data (kept alive here).
        qpos_index, dof_index: the robot's joints in ``qpos`` and ``qvel``.
        sensors: the wrist sensors (their noise block is read in place).
        tool_qpos_index: per tool (per arm: the gripper, the scissors), the qpos indices of
            its two joints (the fingers; the scissors' joint twice): the reading is the
            smaller travel.
        tool_closed: the closed position of each tool.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, qpos_index: np.ndarray,
                 dof_index: np.ndarray, sensors: WristSensors, tool_qpos_index: np.ndarray,
                 tool_closed: np.ndarray) -> None:
        # MjData.warning is an array of (lastinfo, number) int32 pairs: seen as one vector.
        n_warnings = data.warning.number.shape[0]
        warnings = np.ctypeslib.as_array(
            (ctypes.c_int32 * (2 * n_warnings)).from_address(data.warning.lastinfo.ctypes.data)
        )
        first = int(mujoco.mjtWarning.mjWARN_BADQPOS)  # BADQPOS, BADQVEL, BADQACC: adjacent
        if int(mujoco.mjtWarning.mjWARN_BADQACC) != first + 2:  # pragma: no cover - MuJoCo's
            raise ConfigurationError("world readout: MuJoCo's bad-state warnings moved")
        self.bad_state_seen = data.warning.number[first:first + 3].astype(np.int32)
        self.sensors = sensors
        self.block_layout = StateBlock.for_sizes(len(qpos_index), len(sensors.arms))
        buffers = {
            "qpos": data.qpos, "qvel": data.qvel,
            "qpos_index": np.ascontiguousarray(qpos_index, dtype=np.int64),
            "dof_index": np.ascontiguousarray(dof_index, dtype=np.int64),
            "sensordata": data.sensordata, "sensor_index": sensors.sensor_index,
            "bias": sensors.bias, "noise": sensors.noise,
            "site_xpos": data.site_xpos, "site_xmat": data.site_xmat,
            "sensor_sites": sensors.sites,
            "tool_qpos_index": np.ascontiguousarray(tool_qpos_index, dtype=np.int64),
            "tool_closed": np.ascontiguousarray(tool_closed, dtype=np.float64),
            "warnings": warnings, "bad_state_seen": self.bad_state_seen,
        }
        super().__init__("world readout", BUFFERS, buffers, SCALARS,
                         keep_alive=(model, data))
        self.set_scalar("bad_state_first", first)
        self.set_scalar("noisy", int(sensors.noisy))
        self._noise_slot = self.scalar_slot("noise_row")

    def read(self, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
        """A fresh block of the current state, and whether the physics diverged since the
        last read; draws the next noise block from ``rng`` when this one is used up."""
        out = np.empty(self.block_layout.size)
        flags = read_state(self.table, out)
        if flags & NOISE_USED_UP:
            self.sensors.refill_noise(rng)
        return out, bool(flags & DIVERGED)

    def start(self, rng: np.random.Generator) -> None:
        """Draw the first noise block (at reset)."""
        self.sensors.refill_noise(rng)
        self.table[self._noise_slot] = 0

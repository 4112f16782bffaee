"""The wrist force/torque sensors, read as a real 6-axis sensor would give them.

Sign convention (measured on MuJoCo 4.0.1 and tested): the reading is the wrench that the
**arm (the sensor's parent side) exerts on the gripper (the tool side, everything beyond the
``{arm}_ft`` site)**, expressed in the sensor frame (the ``{arm}_ft`` site's axes), the torque
taken about the sensor origin (the site). Its parts:

- the gripper's own weight: at rest the arm holds the gripper up, so the force reads
  +m·g *upwards* (in the sensor frame), m = 0.8 kg → 7.85 N; gravity compensation of the
  arm's joints does not change this (it acts on the joints, not across the sensor);
- anything pushing the gripper: an external force f applied at a point p on the gripper
  (operator's hand, a held bunch's weight through the grasp) reads, at rest, as −f with
  torque −(p − o) × f, o the sensor origin.

So at rest: ``reading = −(f_ext + m g)`` (force) and ``−((p − o) × f_ext + (c − o) × m g)``
(torque, c the gripper's centre of mass), rotated into the sensor frame. In the paper's
notation the wrench the robot exerts on the environment is h = −f_ext, so
``h = R · reading − gripper_weight_wrench(...)`` (rotate the reading to the world, subtract
the weight-holding share +m g; the torque likewise, about the sensor origin).

On top of the physics a configurable constant bias and white Gaussian noise (per sample,
500 Hz) are added, like a real sensor's offset and noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numba as nb
import numpy as np

from vendemmia.errors import InputError
from vendemmia.validation import FloatArray, as_vector


def _zero3() -> FloatArray:
    return np.zeros(3)


@dataclass(frozen=True)
class WristSensorConfig:
    """Bias and noise of the simulated F/T sensors (the same for both wrists).

    Attributes:
        force_bias, torque_bias: (3,) constant offsets in the sensor frame (N, N·m).
        force_noise, torque_noise: standard deviations of white noise per sample (N, N·m).
        noise: add the noise at all (False: exact readings plus bias).
    """

    force_bias: FloatArray = field(default_factory=_zero3)
    torque_bias: FloatArray = field(default_factory=_zero3)
    force_noise: float = 0.15
    torque_noise: float = 0.008
    noise: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "force_bias", as_vector("force_bias", self.force_bias, 3))
        object.__setattr__(self, "torque_bias", as_vector("torque_bias", self.torque_bias, 3))
        for name in ("force_noise", "torque_noise"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0.0:
                raise InputError(name, f"must be finite and >= 0, got {value!r}")

    @classmethod
    def exact(cls) -> WristSensorConfig:
        """No bias, no noise: the physics' wrench."""
        return cls(noise=False)


class WristSensors:
    """Reads both wrist sensors of one ``(model, data)`` pair (views bound once: fast).

    The noise is drawn from the caller's Generator in blocks of ``NOISE_BLOCK`` samples (one
    sample = one draw for every axis of every arm) and used one sample per reading: the same
    white noise as one draw per reading, without a Generator call per physics step.
    """

    NOISE_BLOCK = 256

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, arms: tuple[str, ...],
                 config: WristSensorConfig) -> None:
        self.config = config
        self.arms = arms
        self._data = data
        idx = []
        sites = []
        for arm in arms:
            fa = int(model.sensor(f"{arm}_wrist_force").adr[0])
            ta = int(model.sensor(f"{arm}_wrist_torque").adr[0])
            idx.extend([*range(fa, fa + 3), *range(ta, ta + 3)])
            sites.append(model.site(f"{arm}_ft").id)
        self._idx = np.array(idx, dtype=np.int64)
        self._sites = np.array(sites, dtype=np.int64)
        self._bias = np.tile(np.concatenate([config.force_bias, config.torque_bias]), len(arms))
        self._sigma = np.tile([config.force_noise] * 3 + [config.torque_noise] * 3, len(arms))
        # The MjData buffers (they live as long as ``data``).
        self._sensordata = data.sensordata
        self._site_xmat = data.site_xmat
        self._site_xpos = data.site_xpos
        self._noise_rng: np.random.Generator | None = None
        self._noise = np.zeros((1, self._idx.size))
        self._noise_next = 0
        self._zero_noise = np.zeros(self._idx.size)

    def _noise_sample(self, rng: np.random.Generator | None) -> FloatArray:
        """The next noise sample (6 n,), zeros without noise."""
        if not (self.config.noise and rng is not None):
            return self._zero_noise
        k = self._noise_next
        if rng is not self._noise_rng or k >= self._noise.shape[0]:
            self._noise = rng.standard_normal((self.NOISE_BLOCK, self._idx.size))
            self._noise *= self._sigma
            self._noise_rng = rng
            k = 0
        self._noise_next = k + 1
        return self._noise[k]

    def read(self, rng: np.random.Generator | None) -> tuple[FloatArray, FloatArray]:
        """(6 n,) [force; torque] per arm in the sensor frames, bias and noise included, and
        (n, 4, 4) the world poses of the sensor frames; fresh arrays."""
        wrench = np.empty(self._idx.size)
        poses = np.empty((self._sites.size, 4, 4))
        _read_into(self._sensordata, self._idx, self._bias, self._noise_sample(rng),
                   self._site_xmat, self._site_xpos, self._sites, wrench, poses)
        return wrench, poses


@nb.njit(cache=True, nogil=True)
def _read_into(sensordata: FloatArray, idx: np.ndarray, bias: FloatArray, noise: FloatArray,
               site_xmat: FloatArray, site_xpos: FloatArray, sites: np.ndarray,
               wrench: FloatArray, poses: FloatArray) -> None:
    """The readings (sensor values + bias + noise) and the sensor sites' 4×4 world poses."""
    for i in range(idx.shape[0]):
        wrench[i] = sensordata[idx[i]] + bias[i] + noise[i]
    for k in range(sites.shape[0]):
        s = sites[k]
        for r in range(3):
            for c in range(3):
                poses[k, r, c] = site_xmat[s, 3 * r + c]
            poses[k, r, 3] = site_xpos[s, r]
            poses[k, 3, r] = 0.0
        poses[k, 3, 3] = 1.0


def gripper_weight_wrench(model: mujoco.MjModel, data: mujoco.MjData, arm: str
                          ) -> tuple[FloatArray, FloatArray]:
    """World-frame (force, torque about the sensor) the arm spends holding the gripper still.

    This is what the reading (rotated to the world) shows at rest with nothing touching the
    gripper: +m g up, torque (c − o) × (+m g).
    """
    body = model.body(f"{arm}_gripper").id
    mass = float(model.body_subtreemass[body])
    g = -model.opt.gravity  # points up
    origin = data.site(f"{arm}_ft").xpos
    com = data.subtree_com[body]
    force = mass * g
    return force, np.cross(com - origin, force)

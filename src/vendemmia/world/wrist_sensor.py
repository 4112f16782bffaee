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
    """Both wrist sensors of one ``(model, data)`` pair: where their values are and what is
    added to them. The reading itself is part of the world's readout
    (:mod:`vendemmia.world.readout`), one compiled pass per step.

    Attributes:
        arms: the arms, in the order of the readings.
        sensor_index: (6 n,) indices in ``data.sensordata`` of [force; torque] per arm.
        sites: (n,) the sensor sites (the ``{arm}_ft`` sites).
        bias: (6 n,) the configured bias, in the order of ``sensor_index``.
        noise: (``NOISE_BLOCK``, 6 n) a block of noise samples, one row per reading (zeros
            without noise); :meth:`refill_noise` draws the next block in place.

    The noise is drawn from the world's Generator in blocks (one sample = one draw for every
    axis of every arm): the same white noise as one draw per reading, without a Generator
    call per physics step.
    """

    NOISE_BLOCK = 256

    def __init__(self, model: mujoco.MjModel, arms: tuple[str, ...],
                 config: WristSensorConfig) -> None:
        self.config = config
        self.arms = arms
        idx = []
        sites = []
        for arm in arms:
            fa = int(model.sensor(f"{arm}_wrist_force").adr[0])
            ta = int(model.sensor(f"{arm}_wrist_torque").adr[0])
            idx.extend([*range(fa, fa + 3), *range(ta, ta + 3)])
            sites.append(model.site(f"{arm}_ft").id)
        self.sensor_index = np.array(idx, dtype=np.int64)
        self.sites = np.array(sites, dtype=np.int64)
        self.bias = np.tile(np.concatenate([config.force_bias, config.torque_bias]), len(arms))
        self._sigma = np.tile([config.force_noise] * 3 + [config.torque_noise] * 3, len(arms))
        self.noise = np.zeros((self.NOISE_BLOCK, self.sensor_index.size))

    @property
    def noisy(self) -> bool:
        """Whether readings carry noise."""
        return self.config.noise

    def refill_noise(self, rng: np.random.Generator) -> None:
        """Draw the next block of noise samples into :attr:`noise` (no-op without noise)."""
        if self.config.noise:
            rng.standard_normal(out=self.noise)
            self.noise *= self._sigma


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

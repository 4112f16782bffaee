"""Parameters of the shared controller."""

from __future__ import annotations

from dataclasses import dataclass, field

from vendemmia.errors import ConfigurationError
from vendemmia.tasks.admittance import AdmittanceGains


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of :class:`vendemmia.control.SharedController`.

    Attributes:
        dt: control period Ts (s); the paper's robot and this simulation run at 500 Hz.
        cbf_gain: the CBF gain φ of Eq. 10–11 (1/s); φ·dt < 1.
        gains: admittance gains K_M, K_D, K_P of Eq. 27 (the same for both arms); hand-guiding
            uses K_M and K_D of these with K_P = 0.
        posture_gain: gain (1/s) of the redundancy task toward the nominal posture.
        gaze_gain: gain (1/s) of the head gaze task.
        gaze_weight: weight of the gaze rows over the posture rows in the redundancy level.
    """

    dt: float = 0.002
    cbf_gain: float = 10.0
    gains: AdmittanceGains = field(default_factory=AdmittanceGains)
    posture_gain: float = 1.0
    gaze_gain: float = 4.0
    gaze_weight: float = 10.0

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise ConfigurationError(f"dt: must be > 0, got {self.dt!r}")
        if not 0 < self.cbf_gain * self.dt < 1:
            raise ConfigurationError("cbf_gain: need 0 < cbf_gain·dt < 1 (no overshoot)")
        if not self.posture_gain > 0 or not self.gaze_gain > 0 or not self.gaze_weight > 0:
            raise ConfigurationError("posture_gain, gaze_gain, gaze_weight: must be > 0")

"""Parameters of the shared controller."""

from __future__ import annotations

from dataclasses import dataclass, field

from vendemmia.errors import InputError
from vendemmia.tasks.admittance import AdmittanceGains
from vendemmia.validation import PHYSICAL_LIMIT, as_positive, real_number

#: The control periods accepted (s): from 1 µs (beyond it, K_M/Ts overflows no float but
#: says the period is in the wrong unit) to 1 s.
DT_RANGE = (1e-6, 1.0)


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of :class:`vendemmia.control.SharedController`.

    Attributes:
        dt: control period Ts (s), within :data:`DT_RANGE`; the paper's robot and this
            simulation run at 500 Hz.
        cbf_gain: the CBF gain φ of Eq. 10–11 (1/s); 0 < φ·dt < 1.
        gains: admittance gains K_M, K_D, K_P of Eq. 27 (the same for both arms); hand-guiding
            uses K_M and K_D of these with K_P = 0.
        posture_gain: gain (1/s) of the redundancy task toward the nominal posture.
        gaze_gain: gain (1/s) of the head gaze task.
        gaze_weight: weight of the gaze rows over the posture rows in the redundancy level.
        limit_margin: how far inside their rated range the CBF keeps revolute joints (rad):
            soft limits, as a TIAGo arm's sit 0.02 rad inside its hard ones; ≥ 0.
        linear_limit_margin: the same for prismatic joints (m), ≥ 0.

    Every field is checked when the configuration is built: the numbers real (not a bool, a
    string or a complex number), finite, > 0 (the margins ≥ 0) and at most 1e9
    (:data:`~vendemmia.validation.PHYSICAL_LIMIT`); ``gains`` an :class:`AdmittanceGains`.

    Raises:
        InputError: naming the field (``dt``, ``cbf_gain``, ``gains``, ``posture_gain``,
            ``gaze_gain``, ``gaze_weight``, ``limit_margin``, ``linear_limit_margin``).
    """

    dt: float = 0.002
    cbf_gain: float = 10.0
    gains: AdmittanceGains = field(default_factory=AdmittanceGains)
    posture_gain: float = 1.0
    gaze_gain: float = 4.0
    gaze_weight: float = 10.0
    limit_margin: float = 0.02
    linear_limit_margin: float = 0.005

    def __post_init__(self) -> None:
        dt = as_positive("dt", self.dt)
        if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
            raise InputError("dt", f"must be within [{DT_RANGE[0]:g}, {DT_RANGE[1]:g}] s, "
                             f"got {self.dt!r}")
        cbf_gain = as_positive("cbf_gain", self.cbf_gain)
        if not cbf_gain * dt < 1.0:
            raise InputError("cbf_gain", f"need 0 < cbf_gain·dt < 1 (no overshoot), got "
                             f"{cbf_gain!r}·{dt!r}")
        if not isinstance(self.gains, AdmittanceGains):
            raise InputError("gains", f"expected AdmittanceGains, got {self.gains!r}")
        set_ = object.__setattr__
        set_(self, "dt", dt)
        set_(self, "cbf_gain", cbf_gain)
        for name in ("posture_gain", "gaze_gain", "gaze_weight"):
            set_(self, name, as_positive(name, getattr(self, name), PHYSICAL_LIMIT))
        for name in ("limit_margin", "linear_limit_margin"):
            value = real_number(name, getattr(self, name))
            if not 0.0 <= value <= PHYSICAL_LIMIT:
                raise InputError(name, f"must be finite and ≥ 0, got {getattr(self, name)!r}")
            set_(self, name, value)

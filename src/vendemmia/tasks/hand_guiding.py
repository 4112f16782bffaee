"""Secondary task, hand-guiding mode: the operator leads (paper Eq. 25–26).

The admittance of Eq. 24 with K_P = 0 and a_d = v_d = 0: the end-effector becomes a free
mass–damper that the operator pushes by hand,

    (K_M/Ts + K_D) J q̇ = (K_M/Ts) v_p − h,

so a constant push f_ext (h = −f_ext) drives it at the steady velocity f_ext / K_D
(10 N → 39.5 mm/s with the gains of Eq. 27), and it stops with time constant K_M/K_D once
released. Twists and wrenches are [linear; angular] in the world frame at the TCP.
"""

from __future__ import annotations

from vendemmia.tasks.admittance import AdmittanceGains
from vendemmia.tasks.rows import EqualityRows
from vendemmia.validation import FloatArray, as_positive


class HandGuidingTask:
    """Hand-guiding rows (Eq. 25) for one end-effector.

    Args:
        dt: control period Ts (s).
        gains: K_M and K_D are used; K_P is ignored (it is zero in this mode by definition).
    """

    def __init__(self, dt: float, gains: AdmittanceGains | None = None) -> None:
        self.dt = as_positive("dt", dt)
        self.gains = gains if gains is not None else AdmittanceGains()
        self._inertia_rate = self.gains.mass / self.dt
        self._row_scale = self._inertia_rate + self.gains.damping

    def rows(
        self, jacobian: FloatArray, previous_twist: FloatArray, wrench: FloatArray
    ) -> EqualityRows:
        """The six rows of Eq. 25 given J (6×n), v_p (6,) and h (6,)."""
        return EqualityRows(
            self._row_scale[:, None] * jacobian, self._inertia_rate * previous_twist - wrench
        )

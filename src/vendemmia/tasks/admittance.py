"""Secondary task, autonomous mode: the admittance task of paper Eq. 13–24.

The end-effector should behave as a mass–damper–spring around its planned trajectory,

    K_M ã + K_D ṽ + K_P x̃ = −h,        ã = a_d − a, ṽ = v_d − v, x̃ = x_d ⊖ x,

where h is the measured wrench in the paper's sense: the wrench the robot exerts on the
environment (h = −f_ext for an external wrench f_ext applied to the tool). Approximating
a(t) = (v(t) − v_p)/Ts (Eq. 20), with v_p the end-effector twist of the previous tick, and
v = J q̇ (Eq. 1) gives the task rows (Eq. 24, signs made consistent):

    (K_M/Ts + K_D) J q̇ = K_M a_d + (K_M/Ts) v_p + K_D v_d + K_P x̃ − h.

Consequences that the tests check: a constant push f_ext along +x moves the tool along +x and
it settles at x_d + f/K_P (10 N → 12.5 mm with the gains of Eq. 27), critically damped since
K_D = 2√(K_M K_P). Twists and wrenches are [linear; angular] in the world frame at the TCP;
the orientation error is the rotation vector of R_d Rᵀ (the paper's o_d ∗ o⁻¹).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import InputError
from vendemmia.geometry import rotation_error_into, rotation_log
from vendemmia.robot.kinematics import Pose
from vendemmia.tasks.rows import EqualityRows
from vendemmia.types import (
    PACKED_ACCELERATION,
    PACKED_POSITION,
    PACKED_ROTATION,
    PACKED_TWIST,
    EndEffectorTarget,
)
from vendemmia.validation import FloatArray, as_bounded_vector, as_positive, as_vector


def _paper_mass() -> FloatArray:
    return np.array([20.0, 20.0, 20.0, 3.0, 3.0, 3.0])


def _paper_damping() -> FloatArray:
    return np.array([253.0, 253.0, 253.0, 27.0, 27.0, 27.0])


def _paper_stiffness() -> FloatArray:
    return np.array([800.0, 800.0, 800.0, 60.0, 60.0, 60.0])


@dataclass(frozen=True)
class AdmittanceGains:
    """Diagonal virtual mass, damping and stiffness of one end-effector (Eq. 17–19, 27).

    Attributes:
        mass: K_M, [kg ×3, kg·m² ×3].
        damping: K_D, [N·s/m ×3, N·m·s/rad ×3].
        stiffness: K_P, [N/m ×3, N·m/rad ×3].
    Defaults are the paper's autonomous-mode gains (Eq. 27). Each is six real numbers
    within ±1e9, masses > 0, dampings and stiffnesses ≥ 0; an
    :class:`~vendemmia.InputError` names the field otherwise.
    """

    mass: FloatArray = field(default_factory=_paper_mass)
    damping: FloatArray = field(default_factory=_paper_damping)
    stiffness: FloatArray = field(default_factory=_paper_stiffness)

    def __post_init__(self) -> None:
        for name in ("mass", "damping", "stiffness"):
            value = as_bounded_vector(f"gains.{name}", getattr(self, name), 6)
            object.__setattr__(self, name, value)
        if (self.mass <= 0).any():
            raise InputError("gains.mass", "every virtual mass must be > 0")
        for name in ("damping", "stiffness"):
            if (getattr(self, name) < 0).any():
                raise InputError(f"gains.{name}", "must be ≥ 0")

    @classmethod
    def uniform(
        cls, mass: ArrayLike, damping: ArrayLike, stiffness: ArrayLike
    ) -> AdmittanceGains:
        """Gains from (linear, angular) pairs, e.g. ``uniform((20, 3), (253, 27), (800, 60))``.

        Raises:
            InputError: naming the field (``gains.mass``, …) unless each is two real numbers.
        """
        m, d, k = (np.repeat(as_vector(f"gains.{name}", value, 2), 3)
                   for name, value in (("mass", mass), ("damping", damping),
                                       ("stiffness", stiffness)))
        return cls(m, d, k)


@nb.njit(cache=True, nogil=True)
def admittance_target_into(
    position: FloatArray,
    rotation: FloatArray,
    target: FloatArray,
    previous_twist: FloatArray,
    wrench: FloatArray,
    mass: FloatArray,
    inertia_rate: FloatArray,
    damping: FloatArray,
    stiffness: FloatArray,
    out: FloatArray,
) -> None:
    """Write the right-hand side of Eq. 24 into ``out`` (6,):
    ``K_M a_d + (K_M/Ts) v_p + K_D v_d + K_P x̃ − h``.

    Args:
        position, rotation: the TCP pose (m; 3×3 frame → world).
        target: the packed sample (see :attr:`vendemmia.types.EndEffectorTarget.packed`).
        previous_twist: v_p (m/s, rad/s); wrench: h (N, N·m), world frame.
        mass, inertia_rate, damping, stiffness: K_M, K_M/Ts, K_D, K_P (diagonals, 6 each).
    """
    error = np.empty(6)  # x̃ = x_d ⊖ x (Eq. 16)
    for i in range(3):
        error[i] = target[PACKED_POSITION + i] - position[i]
    rotation_error_into(target[PACKED_ROTATION : PACKED_ROTATION + 9], rotation, error[3:])
    for i in range(6):
        out[i] = (
            mass[i] * target[PACKED_ACCELERATION + i]  # K_M a_d
            + inertia_rate[i] * previous_twist[i]  # (K_M/Ts) v_p
            + damping[i] * target[PACKED_TWIST + i]  # K_D v_d
            + stiffness[i] * error[i]  # K_P x̃
            - wrench[i]  # − h
        )


class AdmittanceTask:
    """Admittance rows (Eq. 24) for one end-effector.

    Args:
        gains: K_M, K_D, K_P (default: Eq. 27).
        dt: control period Ts (s).
    """

    def __init__(self, dt: float, gains: AdmittanceGains | None = None) -> None:
        self.dt = as_positive("dt", dt)
        if gains is not None and not isinstance(gains, AdmittanceGains):
            raise InputError("gains", f"expected AdmittanceGains, got {type(gains).__name__}")
        self.gains = gains if gains is not None else AdmittanceGains()
        self.inertia_rate = self.gains.mass / self.dt
        """K_M / Ts (6,)."""
        self.row_scale = self.inertia_rate + self.gains.damping
        """K_M / Ts + K_D (6,): the rows of Eq. 24 are ``row_scale · J``."""

    def rows(
        self,
        jacobian: FloatArray,
        pose: Pose,
        previous_twist: FloatArray,
        wrench: FloatArray,
        target: EndEffectorTarget,
    ) -> EqualityRows:
        """The six rows (K_M/Ts + K_D) J q̇ = b of Eq. 24.

        Args:
            jacobian: 6×n TCP Jacobian [linear; angular], world frame.
            pose: current TCP pose.
            previous_twist: v_p, the TCP twist of the previous tick (m/s, rad/s).
            wrench: h, the wrench the robot exerts on the environment [N; N·m], world frame.
            target: the desired sample x_d, v_d, a_d.
        """
        g = self.gains
        target_rhs = np.empty(6)
        admittance_target_into(
            pose.position,
            pose.rotation,
            target.packed,
            np.asarray(previous_twist, dtype=np.float64),
            np.asarray(wrench, dtype=np.float64),
            g.mass,
            self.inertia_rate,
            g.damping,
            g.stiffness,
            target_rhs,
        )
        return EqualityRows(self.row_scale[:, None] * jacobian, target_rhs)

    def pose_error(self, pose: Pose, target: EndEffectorTarget) -> FloatArray:
        """x̃ = x_d ⊖ x (Eq. 16): [position error (m); rotation vector (rad)]."""
        return np.concatenate(
            [target.position - pose.position, rotation_log(target.rotation @ pose.rotation.T)]
        )

"""Release detection: has the operator let go of the end-effector? (paper Section IV)

"When he/she releases the end-effector, the robot detects this condition by comparing the
norm of the interaction forces and torques with given thresholds f_min and τ_min, which have
been set to 3 N and 1 Nm, respectively; in detail, when ‖f_R‖ ≤ f_min and ‖τ_R‖ ≤ τ_min for
more than 3 s the robot switches back to autonomous mode."

The detector reads the processed wrench h (gripper weight removed, low-pass filtered: the
controller's :class:`~vendemmia.control.wrench.WrenchProcessor`) once per tick. It arms when
the operator has taken hold of the tool (‖f‖ above ``grab_force`` for ``grab_time``: above
the sensor's drift at rest, below a gentle operator's push): without that, a quiet sensor
before the operator arrives would read as a release. Once armed, it fires when both norms
have stayed at or below their thresholds for more than ``hold_time`` seconds of simulated
time; any tick above either threshold (a spike) restarts the count. :attr:`pushing` tells
whether this tick's force is above ``grab_force`` (the operator still leads the tool).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import InputError
from vendemmia.mission.config import ReleaseSettings


class ReleaseDetector:
    """The 3 N / 1 N·m / 3 s rule on one arm's wrench (see the module docstring)."""

    def __init__(self, settings: ReleaseSettings | None = None) -> None:
        self.settings = settings or ReleaseSettings()
        self.reset()

    def reset(self) -> None:
        """Forget everything: not armed, no quiet time."""
        self.armed = False
        self.pushing = False
        self.grabbed_since: float | None = None
        self.quiet_since: float | None = None
        self.fired_at: float | None = None

    def update(self, time: float, wrench: ArrayLike) -> bool:
        """Feed one tick's h = [f; τ] (N, N·m) at ``time`` (s); True once released.

        A non-finite wrench is not quiet (it restarts the count): a broken reading never
        looks like a release.
        """
        if self.fired_at is not None:
            return True
        h = np.asarray(wrench, dtype=float)
        if h.shape != (6,):
            raise InputError("wrench", f"expected shape (6,), got {h.shape}")
        force = math.sqrt(float(h[0] ** 2 + h[1] ** 2 + h[2] ** 2))
        torque = math.sqrt(float(h[3] ** 2 + h[4] ** 2 + h[5] ** 2))
        s = self.settings
        if not (math.isfinite(force) and math.isfinite(torque)):
            self.quiet_since = None
            self.pushing = False
            return False
        self.pushing = force > s.grab_force
        if not self.pushing:
            self.grabbed_since = None
        elif self.grabbed_since is None:
            self.grabbed_since = time
        if self.grabbed_since is not None and time - self.grabbed_since >= s.grab_time:
            self.armed = True
        quiet = force <= s.force_threshold and torque <= s.torque_threshold
        if not (self.armed and quiet):
            self.quiet_since = None
            return False
        if self.quiet_since is None:
            self.quiet_since = time
        if time - self.quiet_since > s.hold_time:
            self.fired_at = time
            return True
        return False

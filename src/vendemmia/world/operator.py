"""The simulated human operator who, asked for help, hand-guides the end-effector.

It knows the truth (it sees what the cameras could not): when asked to help an arm it picks
the attached bunch whose true cut point is nearest to that arm's tool (or the bunch it is
told), and after a reaction delay grasps the gripper and pulls it with a spring–damper
"virtual hand":

    f = K (h(t) − p) + D (ḣ(t) − ṗ) + tremor,     ‖f‖ ≤ f_max

where p, ṗ are the guided site's position and velocity (``site``: the TCP by default) and h(t)
follows a minimum-jerk path from p at the start of guiding to the true cut point, over
``max(min_duration, distance / mean_speed)`` seconds; after that h tracks the (live) cut
point. The force is applied at the guided site on the gripper body. The operator lets go as
soon as the site is within ``tolerance`` of the cut point after the path has ended (and then
applies nothing), or gives up after ``patience`` seconds of guiding.

States: ``idle`` → ``approaching`` (reaction delay) → ``guiding`` → ``released`` or
``gave_up``; ``absent`` if the operator never comes (scenario ``absent``). The effort is
recorded: ∫‖f‖ dt and the peak force.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from vendemmia.errors import InputError
from vendemmia.validation import FloatArray, as_positive

IDLE = "idle"
APPROACHING = "approaching"
GUIDING = "guiding"
RELEASED = "released"
GAVE_UP = "gave_up"
ABSENT = "absent"


@dataclass(frozen=True)
class OperatorConfig:
    """The operator's parameters.

    Attributes:
        reaction_delay: s from the request to the grasp of the end-effector.
        stiffness: N/m of the virtual hand's spring; ``damping`` N·s/m.
        max_force: N, the force limit.
        tremor: N, RMS of the tremor force (band-limited noise, ≈ 3–10 Hz).
        tolerance: m, lets go when the guided site is this close to the cut point.
        patience: s of guiding before giving up.
        mean_speed: m/s of the hand along the minimum-jerk path; ``min_duration`` s.
        site: the guided point, ``"tcp"`` or ``"blade"``.
    """

    reaction_delay: float = 1.5
    stiffness: float = 300.0
    damping: float = 40.0
    max_force: float = 40.0
    tremor: float = 0.8
    tolerance: float = 0.01
    patience: float = 40.0
    mean_speed: float = 0.08
    min_duration: float = 2.0
    site: str = "tcp"

    def __post_init__(self) -> None:
        for name in ("stiffness", "max_force", "tolerance", "patience", "mean_speed",
                     "min_duration"):
            as_positive(name, getattr(self, name))
        for name in ("reaction_delay", "damping", "tremor"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise InputError(name, f"must be finite and >= 0, got {value!r}")
        if self.site not in ("tcp", "blade"):
            raise InputError("site", f"expected 'tcp' or 'blade', got {self.site!r}")


def minimum_jerk(start: FloatArray, goal: FloatArray, duration: float, t: float
                 ) -> tuple[FloatArray, FloatArray]:
    """Position and velocity of the minimum-jerk path from ``start`` to ``goal`` at ``t``."""
    s = min(max(t / duration, 0.0), 1.0)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration if 0.0 < s < 1.0 else 0.0
    delta = goal - start
    return start + shape * delta, rate * delta


@dataclass
class OperatorStatus:
    """What the operator is doing and what it has spent."""

    state: str = IDLE
    arm: str | None = None
    bunch: int | None = None
    requested_at: float | None = None
    started_at: float | None = None
    ended_at: float | None = None
    effort: float = 0.0  # ∫‖f‖ dt, N·s
    peak_force: float = 0.0  # N
    final_error: float | None = None  # m, site to cut point when it let go / gave up
    force: FloatArray | None = None  # N, the force applied in the last step (world)


class SimulatedOperator:
    """The operator; the simulation calls :meth:`apply` before every physics step."""

    def __init__(
        self,
        model: mujoco.MjModel,
        config: OperatorConfig,
        rng: np.random.Generator,
        present: bool,
        cut_point_of: Callable[[int], FloatArray],
        choose_bunch: Callable[[str, FloatArray], int | None],
    ) -> None:
        self.config = config
        self._model = model
        self._rng = rng
        self._cut_point_of = cut_point_of
        self._choose = choose_bunch
        self.status = OperatorStatus(state=IDLE if present else ABSENT)
        self._present = present
        self._start = np.zeros(3)
        self._duration = 1.0
        self._body = -1
        self._site = -1
        # Tremor: white noise through two first-order low-passes minus a slow one (band-pass).
        self._tremor_state = np.zeros((2, 3))

    @property
    def present(self) -> bool:
        """Whether the operator exists in this world (False in scenario ``absent``)."""
        return self._present

    def request_help(self, arm: str, time: float, bunch: int | None = None) -> bool:
        """Ask for help with ``arm``; False (and nothing happens) if absent or already busy."""
        if arm not in ("left", "right"):
            raise InputError("arm", f"expected 'left' or 'right', got {arm!r}")
        if not self._present or self.status.state in (APPROACHING, GUIDING):
            return False
        self.status = OperatorStatus(state=APPROACHING, arm=arm, bunch=bunch, requested_at=time)
        self._body = self._model.body(f"{arm}_gripper").id
        self._site = self._model.site(f"{arm}_{self.config.site}").id
        self._tremor_state[:] = 0.0
        return True

    def cancel(self) -> None:
        """Stop helping (the operator lets go at once)."""
        if self.status.state in (APPROACHING, GUIDING):
            self.status.state = RELEASED
            self.status.force = np.zeros(3)

    def _tremor(self, dt: float) -> FloatArray:
        if self.config.tremor <= 0.0:
            return np.zeros(3)
        # Band-pass ≈ 3–10 Hz: fast low-pass (10 Hz) minus slow low-pass (3 Hz) of white noise.
        a_fast = 1.0 - math.exp(-2 * math.pi * 10.0 * dt)
        a_slow = 1.0 - math.exp(-2 * math.pi * 3.0 * dt)
        white = self._rng.standard_normal(3) / math.sqrt(dt)
        self._tremor_state[0] += a_fast * (white - self._tremor_state[0])
        self._tremor_state[1] += a_slow * (self._tremor_state[0] - self._tremor_state[1])
        band = self._tremor_state[0] - self._tremor_state[1]
        # Scale: the band's RMS for unit white noise is ≈ sqrt(2π(10 − 3)/2) ... normalise.
        scale = self.config.tremor / math.sqrt(math.pi * (10.0 - 3.0))
        return scale * band

    def apply(self, data: mujoco.MjData) -> bool:
        """Add the operator's force to ``data.xfrc_applied`` for the coming step (call before
        ``mj_step``); True if it applied a force."""
        st = self.status
        if st.state not in (APPROACHING, GUIDING):
            return False
        t = float(data.time)
        dt = float(self._model.opt.timestep)
        site_pos = data.site_xpos[self._site].copy()
        if st.state == APPROACHING:
            if t - (st.requested_at or 0.0) < self.config.reaction_delay:
                return False
            if st.bunch is None:
                st.bunch = self._choose(st.arm or "right", site_pos)
            if st.bunch is None:  # nothing to help with
                st.state = GAVE_UP
                st.ended_at = t
                return False
            st.state = GUIDING
            st.started_at = t
            self._start = site_pos
            goal = self._cut_point_of(st.bunch)
            distance = float(np.linalg.norm(goal - site_pos))
            self._duration = max(self.config.min_duration, distance / self.config.mean_speed)
        goal = self._cut_point_of(st.bunch)  # type: ignore[arg-type]
        elapsed = t - (st.started_at or t)
        error = float(np.linalg.norm(goal - site_pos))
        if elapsed >= self._duration and error <= self.config.tolerance:
            self._let_go(t, error, RELEASED)
            return False
        if elapsed > self.config.patience:
            self._let_go(t, error, GAVE_UP)
            return False
        hand, hand_vel = minimum_jerk(self._start, goal, self._duration, elapsed)
        # Site velocity (world) from the body's spatial velocity.
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self._model, data, mujoco.mjtObj.mjOBJ_SITE, self._site, vel, 0)
        force = self.config.stiffness * (hand - site_pos) + self.config.damping * (
            hand_vel - vel[3:]
        )
        force += self._tremor(dt)
        norm = float(np.linalg.norm(force))
        if norm > self.config.max_force:
            force *= self.config.max_force / norm
            norm = self.config.max_force
        com = data.xipos[self._body]
        data.xfrc_applied[self._body, :3] += force
        data.xfrc_applied[self._body, 3:] += np.cross(site_pos - com, force)
        st.force = force
        st.effort += norm * dt
        st.peak_force = max(st.peak_force, norm)
        return True

    def _let_go(self, t: float, error: float, state: str) -> None:
        st = self.status
        st.state = state
        st.ended_at = t
        st.final_error = error
        st.force = np.zeros(3)

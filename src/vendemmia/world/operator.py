"""The simulated human operator who, asked for help, hand-guides the end-effector.

It is told which bunch to help with (the robot names the bunch its perception asked about)
and knows that bunch's truth (it sees what the cameras could not): the TCP pose that grasps
the peduncle with the blade on the true cut point (``vendemmia.robot.tool.cut_pose``). After
a reaction delay it grasps the gripper and moves it with a spring–damper "virtual hand":

    f = K (h(t) − p) + D (ḣ(t) − ṗ) + tremor,          ‖f‖ ≤ f_max
    τ = K_r log(R_h(t) Rᵀ) + D_r (ω_h(t) − ω),         ‖τ‖ ≤ τ_max

where p, ṗ are the guided site's position and velocity (``site``: the TCP by default), R, ω
the gripper's orientation and angular velocity, and the hand (h, R_h) follows minimum-jerk
paths from the gripper's pose at the start of guiding to the goal pose (the guided site where
it is when the TCP is at the cut pose; the cut pose's orientation). Like a person, who brings
the tool in front of the stem and then onto it (a straight line from a side view, or from a
grasp that failed on a cane, runs through the canopy and pins the gripper against a cane:
the wrist then reads next to nothing, the operator's push and the cane's cancel), the path
passes through the approach point ``approach_distance`` in front of the goal along the cut
pose's approach axis (unless the tool starts within 2 cm of it): start → approach point, each
segment over ``max(min_duration, length / mean_speed)`` seconds (the second at least
``min_duration / 2``), the rotation turned to the goal's on the first, by the same
minimum-jerk profile on the rotation angle. After that the hand tracks the (live) goal and,
like a person who finds the tool held back (a cane pressing on it), pushes harder the longer
it stays off: the springs' errors are integrated at the rate ``persistence`` (1/s) into the
force and torque (within their limits). A person who finds the tool stuck (no
:data:`PROGRESS` closer to the goal in :data:`STUCK_TIME` seconds after the path has ended:
the gripper pinned against a shoot across the way, the push and the shoot's reaction
cancelling on the wrist) brings it back out and in again with the approach turned about the
stem, by each of :data:`RETRY_TURNS` in turn (the stem stays where it is, the tool comes
from another side). The wrench is applied at the guided site on the gripper body. The
operator lets go as soon as the site is within ``tolerance`` of its goal and the gripper
within ``angle_tolerance`` of the goal orientation after the path has ended (and then
applies nothing), or gives up after ``patience`` seconds of guiding.

States: ``idle`` → ``approaching`` (reaction delay) → ``guiding`` → ``released`` or
``gave_up``; ``absent`` if the operator never comes (scenario ``absent``). The effort is
recorded over the episode's requests: ∫‖f‖ dt and the peak force.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from vendemmia.errors import InputError
from vendemmia.geometry import rotation_exp, rotation_log
from vendemmia.robot.farming_robot import GRIP_DEPTH
from vendemmia.validation import FloatArray, as_positive

CutPose = tuple[FloatArray, FloatArray]  # TCP (position (3,), rotation (3, 3)), world frame

IDLE = "idle"
APPROACHING = "approaching"
GUIDING = "guiding"
RELEASED = "released"
GAVE_UP = "gave_up"
ABSENT = "absent"

APPROACH_SKIP = 0.02  # m: a tool this close to the approach point goes straight to the goal
PROGRESS = 0.005  # m closer to the goal that counts as progress ...
STUCK_TIME = 2.0  # s ... within this time, else the tool is stuck
RETRY_TURNS = (0.45, -0.45)  # rad about the stem for the approaches tried after the first


@dataclass(frozen=True)
class OperatorConfig:
    """The operator's parameters.

    Attributes:
        reaction_delay: s from the request to the grasp of the end-effector.
        stiffness: N/m of the virtual hand's spring; ``damping`` N·s/m.
        max_force: N, the force limit.
        rotational_stiffness: N·m/rad of the hand's rotational spring;
            ``rotational_damping`` N·m·s/rad; ``max_torque`` N·m, its limit.
        persistence: 1/s, how fast the hand pushes harder while held off its goal after the
            path has ended (0: a pure spring–damper).
        tremor: N, RMS of the tremor force (band-limited noise, ≈ 3–10 Hz).
        tolerance: m, lets go when the guided site is this close to its goal ...
        angle_tolerance: rad, ... and the gripper's orientation this close to the goal's.
        patience: s of guiding before giving up.
        mean_speed: m/s of the hand along the minimum-jerk path; ``min_duration`` s.
        approach_distance: m in front of the goal, along the cut pose's approach axis, that
            the hand passes through (0: a straight line to the goal).
        grip_drop: m below the true cut point a person puts the blades, clear of the shoot
            that runs on past the junction (as far as the berries leave room:
            ``world.grip_point``).
        site: the guided point, ``"tcp"`` or ``"blade"``.
    """

    reaction_delay: float = 1.5
    stiffness: float = 300.0
    damping: float = 40.0
    max_force: float = 40.0
    rotational_stiffness: float = 4.0
    rotational_damping: float = 0.6
    max_torque: float = 3.0
    persistence: float = 1.0
    tremor: float = 0.8
    tolerance: float = 0.01
    angle_tolerance: float = 0.1
    patience: float = 40.0
    mean_speed: float = 0.08
    min_duration: float = 2.0
    approach_distance: float = 0.08
    grip_drop: float = 0.018
    site: str = "tcp"

    def __post_init__(self) -> None:
        for name in ("stiffness", "max_force", "rotational_stiffness", "max_torque",
                     "tolerance", "angle_tolerance", "patience", "mean_speed", "min_duration"):
            as_positive(name, getattr(self, name))
        for name in ("reaction_delay", "damping", "rotational_damping", "persistence",
                     "tremor", "approach_distance", "grip_drop"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise InputError(name, f"must be finite and >= 0, got {value!r}")
        if self.site not in ("tcp", "blade"):
            raise InputError("site", f"expected 'tcp' or 'blade', got {self.site!r}")
        if self.tolerance > 0.05:
            raise InputError("tolerance", f"at most 0.05 m, got {self.tolerance!r}")
        if self.grip_drop > 0.04:
            raise InputError("grip_drop", f"at most 0.04 m, got {self.grip_drop!r}")
        if self.approach_distance > 0.3:
            raise InputError("approach_distance", f"at most 0.3 m, got "
                             f"{self.approach_distance!r}")
        if self.angle_tolerance > 0.5:
            raise InputError("angle_tolerance", f"at most 0.5 rad, got "
                             f"{self.angle_tolerance!r}")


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
    approaches: int = 0  # paths toward the goal begun on this request (1 + the tries again)
    final_error: float | None = None  # m, site to its goal when it let go / gave up
    final_angle_error: float | None = None  # rad, orientation to the goal's, likewise
    force: FloatArray | None = None  # N, the force applied in the last step (world)
    torque: FloatArray | None = None  # N·m, the torque applied in the last step (world)


class SimulatedOperator:
    """The operator; the simulation calls :meth:`apply` before every physics step."""

    def __init__(
        self,
        model: mujoco.MjModel,
        config: OperatorConfig,
        rng: np.random.Generator,
        present: bool,
        cut_pose_of: Callable[[int], CutPose],
    ) -> None:
        self.config = config
        self._model = model
        self._rng = rng
        self._cut_pose_of = cut_pose_of
        self.status = OperatorStatus(state=IDLE if present else ABSENT)
        self._present = present
        self._start = np.zeros(3)
        self._start_rotation = np.eye(3)
        self._duration = 1.0  # s, of the whole path
        self._first = 1.0  # s, of its first segment
        self._via = False  # whether it passes through the approach point
        self._path_start = 0.0  # s, when the current path began
        self._turn = 0.0  # rad about the stem, of the approach being tried
        self._tries = 0  # approaches tried again after a stuck one
        self._progress: tuple[float, float] | None = None  # (s, m): last progress, its error
        self._body = -1
        self._site = -1
        self._site_offset = np.zeros(3)  # the guided site in the TCP frame
        self._push = np.zeros(6)  # the persistence's integrated [force; torque] (N, N·m)
        # Tremor: white noise through two first-order low-passes minus a slow one (band-pass).
        self._tremor_state = np.zeros((2, 3))

    @property
    def present(self) -> bool:
        """Whether the operator exists in this world (False in scenario ``absent``)."""
        return self._present

    def request_help(self, arm: str, time: float, bunch: int) -> bool:
        """Ask for help with ``arm`` and bunch ``bunch`` (checked by the caller); False (and
        nothing happens) if absent or busy with the other arm. Asked again about the arm it
        is still holding, the operator starts over (a person asked again tries again). The
        effort and peak force add up over the episode's requests."""
        if arm not in ("left", "right"):
            raise InputError("arm", f"expected 'left' or 'right', got {arm!r}")
        busy = self.status.state in (APPROACHING, GUIDING)
        if not self._present or (busy and self.status.arm != arm):
            return False
        self.status = OperatorStatus(state=APPROACHING, arm=arm, bunch=bunch, requested_at=time,
                                     effort=self.status.effort,
                                     peak_force=self.status.peak_force)
        self._body = self._model.body(f"{arm}_gripper").id
        self._site = self._model.site(f"{arm}_{self.config.site}").id
        tcp = self._model.site(f"{arm}_tcp").id
        self._site_offset = self._model.site_pos[self._site] - self._model.site_pos[tcp]
        self._tremor_state[:] = 0.0
        self._turn, self._tries = 0.0, 0
        return True

    def cancel(self) -> None:
        """Stop helping (the operator lets go at once)."""
        if self.status.state in (APPROACHING, GUIDING):
            self.status.state = RELEASED
            self.status.force = np.zeros(3)
            self.status.torque = np.zeros(3)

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

    def _goal(self) -> tuple[FloatArray, FloatArray]:
        """The guided site's goal position and the gripper's goal rotation (world)."""
        position, rotation = self._cut_pose_of(self.status.bunch)  # type: ignore[arg-type]
        if self._turn != 0.0:  # the same grip on the stem, approached from another side
            stem = position - GRIP_DEPTH * rotation[:, 0]
            turn = rotation_exp(self._turn * rotation[:, 2])
            position, rotation = stem + turn @ (position - stem), turn @ rotation
        return position + rotation @ self._site_offset, rotation

    def _start_guiding(self, t: float, site_pos: FloatArray, rotation: FloatArray) -> None:
        """Start a path from the tool's pose (the first, or one tried again)."""
        st = self.status
        if st.state != GUIDING:
            st.state = GUIDING
            st.started_at = t
        self._path_start = t
        self._progress = None
        st.approaches += 1
        self._start = site_pos
        self._start_rotation = rotation.copy()
        self._push[:] = 0.0
        cfg = self.config
        goal, rotation_goal = self._goal()
        waypoint = self._waypoint(goal, rotation_goal)
        self._via = cfg.approach_distance > 0.0 and \
            float(np.linalg.norm(waypoint - site_pos)) > APPROACH_SKIP
        first = waypoint if self._via else goal
        self._first = max(cfg.min_duration, float(np.linalg.norm(first - site_pos))
                          / cfg.mean_speed)
        second = max(0.5 * cfg.min_duration, cfg.approach_distance / cfg.mean_speed)
        self._duration = self._first + (second if self._via else 0.0)

    def _waypoint(self, goal: FloatArray, goal_rotation: FloatArray) -> FloatArray:
        """The approach point in front of the (live) goal."""
        return goal - self.config.approach_distance * goal_rotation[:, 0]

    def _hand_position(self, goal: FloatArray, goal_rotation: FloatArray, elapsed: float
                       ) -> tuple[FloatArray, FloatArray]:
        """The hand's position and velocity on its path (see the module docstring)."""
        if not self._via:
            return minimum_jerk(self._start, goal, self._first, elapsed)
        waypoint = self._waypoint(goal, goal_rotation)
        if elapsed < self._first:
            return minimum_jerk(self._start, waypoint, self._first, elapsed)
        return minimum_jerk(waypoint, goal, self._duration - self._first,
                            elapsed - self._first)

    def _hand_rotation(self, goal: FloatArray, elapsed: float
                       ) -> tuple[FloatArray, FloatArray]:
        """The hand's rotation on its minimum-jerk path to ``goal`` and its angular velocity
        (world): turned on the first segment."""
        turn = rotation_log(goal @ self._start_rotation.T)  # world-frame rotation vector
        share, rate = minimum_jerk(np.zeros(3), turn, self._first, elapsed)
        return rotation_exp(share) @ self._start_rotation, rate

    def apply(self, data: mujoco.MjData) -> bool:
        """Add the operator's wrench to ``data.xfrc_applied`` for the coming step (call before
        ``mj_step``); True if it applied one."""
        st = self.status
        if st.state not in (APPROACHING, GUIDING):
            return False
        t = float(data.time)
        dt = float(self._model.opt.timestep)
        cfg = self.config
        site_pos = data.site_xpos[self._site].copy()
        rotation = data.xmat[self._body].reshape(3, 3)
        if st.state == APPROACHING:
            if t - (st.requested_at or 0.0) < cfg.reaction_delay:
                return False
            self._start_guiding(t, site_pos, rotation)
        goal, goal_rotation = self._goal()
        elapsed = 0.0 if st.started_at is None else t - st.started_at
        error = float(np.linalg.norm(goal - site_pos))
        if t - self._path_start >= self._duration and self._stuck(t, error):
            self._turn = RETRY_TURNS[self._tries]
            self._tries += 1
            self._start_guiding(t, site_pos, rotation)
            goal, goal_rotation = self._goal()
            error = float(np.linalg.norm(goal - site_pos))
        on_path = t - self._path_start
        turn = rotation_log(goal_rotation @ rotation.T)
        angle_error = float(np.linalg.norm(turn))
        if (on_path >= self._duration and error <= cfg.tolerance
                and angle_error <= cfg.angle_tolerance):
            self._let_go(t, error, angle_error, RELEASED)
            return False
        if elapsed > cfg.patience:
            self._let_go(t, error, angle_error, GAVE_UP)
            return False
        hand, hand_vel = self._hand_position(goal, goal_rotation, on_path)
        hand_rotation, hand_rate = self._hand_rotation(goal_rotation, on_path)
        # The site's velocity and the body's angular velocity (world).
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self._model, data, mujoco.mjtObj.mjOBJ_SITE, self._site, vel, 0)
        if on_path >= self._duration:
            self._persist(goal - site_pos, turn, dt)
        force = (cfg.stiffness * (hand - site_pos) + cfg.damping * (hand_vel - vel[3:])
                 + self._tremor(dt) + self._push[:3])
        norm = float(np.linalg.norm(force))  # the whole push within the limit
        if norm > cfg.max_force:
            force *= cfg.max_force / norm
            norm = cfg.max_force
        torque = (cfg.rotational_stiffness * rotation_log(hand_rotation @ rotation.T)
                  + cfg.rotational_damping * (hand_rate - vel[:3]) + self._push[3:])
        torque_norm = float(np.linalg.norm(torque))
        if torque_norm > cfg.max_torque:
            torque *= cfg.max_torque / torque_norm
        com = data.xipos[self._body]
        data.xfrc_applied[self._body, :3] += force
        data.xfrc_applied[self._body, 3:] += np.cross(site_pos - com, force) + torque
        st.force = force
        st.torque = torque
        st.effort += norm * dt
        st.peak_force = max(st.peak_force, norm)
        return True

    def _stuck(self, t: float, error: float) -> bool:
        """Whether the tool has made no progress toward the goal for STUCK_TIME (and another
        approach is left to try)."""
        if self._progress is None or error < self._progress[1] - PROGRESS:
            self._progress = (t, error)
            return False
        return (t - self._progress[0] >= STUCK_TIME and error > self.config.tolerance
                and self._tries < len(RETRY_TURNS))

    def _persist(self, error: FloatArray, turn: FloatArray, dt: float) -> None:
        """Integrate the errors into the extra push, each part within its limit."""
        cfg = self.config
        rate = cfg.persistence * dt
        self._push[:3] += rate * cfg.stiffness * error
        self._push[3:] += rate * cfg.rotational_stiffness * turn
        for part, limit in ((self._push[:3], cfg.max_force), (self._push[3:], cfg.max_torque)):
            norm = float(np.linalg.norm(part))
            if norm > limit:
                part *= limit / norm

    def _let_go(self, t: float, error: float, angle_error: float, state: str) -> None:
        st = self.status
        st.state = state
        st.ended_at = t
        st.final_error = error
        st.final_angle_error = angle_error
        st.force = np.zeros(3)
        st.torque = np.zeros(3)

"""The seam between the shared controller and what computes a tick: :class:`TickEngine`.

A tick engine turns one tick's readings and targets into a joint-velocity command by
building the hierarchy of the paper (Section II-B; box of Eq. 9–12, interaction level of
Eq. 24/25, redundancy level) and solving it lexicographically (Eq. 4). Two engines
implement it:

* :class:`~vendemmia.control.reference.ReferenceEngine`: plain NumPy, built from the task
  classes' own rows and :class:`~vendemmia.hqp.HierarchicalSolver` — the code to read next
  to the paper;
* :class:`~vendemmia.control.compiled.CompiledEngine`: the same tick in one compiled call
  (Numba, MuJoCo's kinematics called from it), 4–7× faster; the default.

Both are built from one :class:`~vendemmia.control.hierarchy.TickTasks` and give the same
command to within 1e-9 (``tests/test_control_engines.py``). The controller
(:class:`~vendemmia.control.SharedController`) validates the inputs, keeps the arms' modes
and hold poses and hands an engine only readings of the right shape and kind (float64);
whether they are finite is the engine's to find, in the same pass as the rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Protocol

from vendemmia.hqp import HierarchicalSolver, HqpResult, Level
from vendemmia.tasks.rows import VelocityBox
from vendemmia.types import ArmMode, EndEffectorTarget
from vendemmia.validation import FloatArray

__all__ = ["LEVEL_NAMES", "READING_FIELDS", "TickEngine", "TickResult"]

#: The hierarchy's levels below the box, highest priority first.
LEVEL_NAMES = ("interaction", "redundancy")
#: The readings an engine checks, in the order it checks them (the first bad one is named).
READING_FIELDS = ("q", "qdot", "wrenches", "gaze_target")


class TickResult(NamedTuple):
    """What an engine computed for one tick.

    Attributes:
        qdot: the joint-velocity command (n,) (rad/s or m/s); zeros when ``bad_field``.
        tcp_pose_array: per arm the TCP position (m) and rotation (row-major, frame → world)
            at this tick's q, world frame (arms, 12).
        tcp_twists: J q̇ per arm (arms, 6) [m/s; rad/s], world frame.
        box_relaxation: the largest move of a CBF bound into the velocity limits (Eq. 12).
        hqp: the solver's result (None when ``bad_field``).
        bad_field: empty, or the reading (one of :data:`READING_FIELDS`) that is not finite
            or beyond ±1e9, or ``"hierarchy"`` when a task row is not finite.
    """

    qdot: FloatArray
    tcp_pose_array: FloatArray
    tcp_twists: FloatArray
    box_relaxation: float
    hqp: HqpResult | None
    bad_field: str = ""


class TickEngine(Protocol):
    """One tick of the hierarchy, from readings to a command (module docstring)."""

    #: The solver of the cascade (its variable u: q̇, or q̇ with a tracked base reduced).
    solver: HierarchicalSolver

    def tick(
        self,
        q: FloatArray,
        qdot: FloatArray | None,
        wrenches: FloatArray,
        targets: Sequence[EndEffectorTarget | None],
        modes: Sequence[ArmMode],
        gaze_target: FloatArray | None,
    ) -> TickResult:
        """Compute one command.

        Args:
            q: joint positions (n,) (rad or m), float64.
            qdot: measured joint velocities (n,), giving v_p = J q̇ in Eq. 20, or None: then
                v_p is the TCP twist of the engine's previous command.
            wrenches: h per arm (arms, 6) [N; N·m], world frame, about the TCP.
            targets: per arm (description order) the sample to track; None for an arm in
                hand-guiding mode.
            modes: per arm its mode: Eq. 24 (autonomous) or Eq. 25 (hand-guiding).
            gaze_target: a world point (3,) (m) for the head camera, or None.
        """
        ...

    def warm_up(self, q: FloatArray) -> None:
        """Run the tick's paths once at ``q`` (joint positions) and forget them: whatever
        loads or compiles on first use does so here, not in the first real tick."""
        ...

    def forget_motion(self) -> None:
        """Take the previous command as zero: v_p = 0 at the next tick without measured q̇
        (after a rejected tick, or a reset)."""
        ...

    @property
    def last_problem(self) -> tuple[tuple[Level, ...], VelocityBox] | None:
        """A copy of the hierarchy and box of the last solved tick on the solver's
        variable; None before the first one or after a tick with a bad reading."""
        ...

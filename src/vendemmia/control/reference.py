"""The reference tick engine: the paper's hierarchy in plain NumPy, one task at a time.

Read it next to Section II-B of the paper. One tick (:meth:`ReferenceEngine.tick`):

1. the kinematics at q: TCP poses x and Jacobians J (Eq. 1–2), MuJoCo through its bindings;
2. v_p of Eq. 20: J q̇ from a measured q̇, else the twist of the previous command;
3. the interaction level, per arm the six rows of its mode: admittance (Eq. 24)
   ``(K_M/Ts + K_D) J q̇ = K_M a_d + (K_M/Ts) v_p + K_D v_d + K_P x̃ − h`` or hand-guiding
   (Eq. 25) ``(K_M/Ts + K_D) J q̇ = (K_M/Ts) v_p − h`` (``tasks.admittance``,
   ``tasks.hand_guiding``);
4. the redundancy level: the head gaze (weighted) and the posture (``tasks.gaze``,
   ``tasks.posture``);
5. the box: CBF joint limits ∩ velocity limits (Eq. 9–12, ``tasks.joint_limits``);
6. a tracked base's no-slip constraint eliminated: rows and box on u, q̇ = T u
   (``tasks.planar_base``);
7. the strict cascade of Eq. 4 (:class:`~vendemmia.hqp.HierarchicalSolver`), then
   q̇ = T u and the TCP twists J q̇.

It is the specification of :class:`~vendemmia.control.compiled.CompiledEngine`, which
computes the same tick in one compiled call; ``tests/test_control_engines.py`` holds the
two within 1e-9 of each other.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vendemmia.control.engine import LEVEL_NAMES, TickResult
from vendemmia.control.hierarchy import TickTasks
from vendemmia.hqp import HierarchicalSolver, Level
from vendemmia.tasks.rows import EqualityRows, VelocityBox
from vendemmia.types import ArmMode, EndEffectorTarget
from vendemmia.validation import PHYSICAL_LIMIT, FloatArray

__all__ = ["ReferenceEngine"]


def _bounded(array: FloatArray | None) -> bool:
    """Every entry finite and within ±PHYSICAL_LIMIT (None: nothing to check)."""
    return array is None or bool(np.all(np.abs(array) <= PHYSICAL_LIMIT))


class ReferenceEngine:
    """The tick of the module docstring, from the task objects' own rows.

    Args:
        tasks: the hierarchy's tasks (read at every tick: a change to a task's parameters
            takes effect at the next tick).
        solver: the cascade's solver, on the variable u (``tasks.n_u`` entries).
    """

    def __init__(self, tasks: TickTasks, solver: HierarchicalSolver) -> None:
        self.tasks = tasks
        self.solver = solver
        self.kinematics = tasks.kinematics
        self._arms = len(self.kinematics.tcp_site_ids)
        self._previous_twists = np.zeros((self._arms, 6))
        self._last_problem: tuple[tuple[Level, ...], VelocityBox] | None = None

    def forget_motion(self) -> None:
        self._previous_twists = np.zeros((self._arms, 6))

    def warm_up(self, q: FloatArray) -> None:
        """Run a tick at ``q`` and forget it (the task kernels load here)."""
        arms = self._arms
        self.tick(q, None, np.zeros((arms, 6)), [None] * arms, [ArmMode.HAND_GUIDING] * arms,
                  None)
        self.solver.reset(free_guess_levels=len(LEVEL_NAMES))  # as a fresh controller
        self.forget_motion()
        self._last_problem = None

    @property
    def last_problem(self) -> tuple[tuple[Level, ...], VelocityBox] | None:
        return self._last_problem

    def tick(
        self,
        q: FloatArray,
        qdot: FloatArray | None,
        wrenches: FloatArray,
        targets: Sequence[EndEffectorTarget | None],
        modes: Sequence[ArmMode],
        gaze_target: FloatArray | None,
    ) -> TickResult:
        """One command (see :meth:`vendemmia.control.engine.TickEngine.tick`)."""
        tasks, kin = self.tasks, self.kinematics
        if tasks.head_site is None:
            gaze_target = None  # no camera to point
        self._last_problem = None
        for field, reading in zip(("q", "qdot", "wrenches", "gaze_target"),
                                  (q, qdot, wrenches, gaze_target), strict=True):
            if not _bounded(reading):
                return self._rejected(field)

        kin.update_unchecked(q)  # 1. kinematics
        jacobian = kin.tcp_jacobian().copy()  # (6 arms, n), [linear; angular] per arm
        poses = kin.tcp_poses()
        # 2. v_p of Eq. 20
        if qdot is not None:
            previous = (jacobian @ qdot).reshape(self._arms, 6)
        else:
            previous = self._previous_twists
        # 3.–4. the two levels on q̇, 5. the box on q̇
        interaction = self._interaction(jacobian, poses, previous, wrenches, targets, modes)
        redundancy = self._redundancy(q, gaze_target)
        box = tasks.joint_limits.box(q)
        rows = (interaction, redundancy)
        if not all(np.isfinite(r.matrix).all() and np.isfinite(r.target).all() for r in rows):
            return self._rejected("hierarchy")
        # 6. on u
        lower, upper = box.lower, box.upper
        base = tasks.base
        if base is not None:
            yaw = float(q[base.yaw_index])
            rows = tuple(EqualityRows(base.reduce_matrix(r.matrix, yaw), r.target) for r in rows)
            lower, upper = base.reduce_box(box.lower, box.upper, yaw)
        levels = tuple(Level(name, eq_matrix=r.matrix, eq_target=r.target)
                       for name, r in zip(LEVEL_NAMES, rows, strict=True))
        # 7. the cascade, then q̇ = T u and J q̇
        result = self.solver.solve(levels, lower, upper)
        command = result.x if base is None else base.expand(result.x, yaw)
        twists = (jacobian @ command).reshape(self._arms, 6)
        self._previous_twists = twists
        self._last_problem = (levels, VelocityBox(lower, upper, box.relaxation))
        pose_array = np.array([np.concatenate([p.position, p.rotation.ravel()]) for p in poses])
        return TickResult(command.copy(), pose_array, twists.copy(),
                          float(box.relaxation.max()), result)

    def _interaction(self, jacobian: FloatArray, poses: Sequence, previous: FloatArray,
                     wrenches: FloatArray, targets: Sequence[EndEffectorTarget | None],
                     modes: Sequence[ArmMode]) -> EqualityRows:
        """Per arm the six rows of Eq. 24 (autonomous) or Eq. 25 (hand-guiding), stacked."""
        tasks = self.tasks
        blocks = []
        for k, (mode, target) in enumerate(zip(modes, targets, strict=True)):
            arm_jacobian = jacobian[6 * k : 6 * k + 6]
            if mode is ArmMode.HAND_GUIDING:
                blocks.append(tasks.hand_guiding.rows(arm_jacobian, previous[k], wrenches[k]))
            else:
                assert target is not None  # the controller resolves every autonomous target
                blocks.append(tasks.admittance.rows(arm_jacobian, poses[k], previous[k],
                                                    wrenches[k], target))
        return EqualityRows(np.vstack([b.matrix for b in blocks]),
                            np.concatenate([b.target for b in blocks]))

    def _redundancy(self, q: FloatArray, gaze_target: FloatArray | None) -> EqualityRows:
        """The weighted gaze rows (when a point is given), then the posture's rows: every
        joint's, or with the gaze those of the joints it leaves to the posture."""
        tasks, kin = self.tasks, self.kinematics
        posture = tasks.posture.rows(q)
        if gaze_target is None:
            return posture
        site = tasks.head_site
        assert site is not None
        gaze = tasks.gaze.rows(kin.site_jacobian(site), kin.site_pose(site), gaze_target)
        keep = tasks.posture_rows_with_gaze
        weight = tasks.gaze_weight
        return EqualityRows(np.vstack([weight * gaze.matrix, posture.matrix[keep]]),
                            np.concatenate([weight * gaze.target, posture.target[keep]]))

    def _rejected(self, field: str) -> TickResult:
        n = self.kinematics.n
        return TickResult(np.zeros(n), np.zeros((0, 12)), np.zeros((self._arms, 6)), 0.0,
                          None, field)

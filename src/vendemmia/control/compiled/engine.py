"""The compiled tick engine: the reference engine's tick in one compiled call.

:class:`CompiledEngine` computes what :class:`~vendemmia.control.reference.ReferenceEngine`
computes (``tests/test_control_engines.py`` holds them within 1e-9) at ≈ 1/10 of its cost:
MuJoCo's kinematics, the rows of every task (the same compiled task functions the task
classes call), the box and the solver's exact active-set check run in one compiled call
(:func:`~vendemmia.control.compiled.assembly.run_tick`) on buffers allocated once, addressed
through one table (:mod:`~vendemmia.control.compiled.tick_table`). A tick the check does
not settle goes to the DAQP cascade on the same rows (:class:`~vendemmia.hqp.compiled_check.
CompiledCheck`).

The task parameters (gains, limits, the posture's nominal configuration) are copied into
the engine's buffers when it is built: change them through the controller's configuration
(a new controller), not through the task objects. An engine cannot be copied or pickled: its
table holds raw addresses of its own buffers.
"""

from __future__ import annotations

from collections.abc import Sequence
from time import perf_counter

import numpy as np

from vendemmia.address_table import HoldsAddresses
from vendemmia.control.compiled.assembly import (
    BAD_READING_FIELDS,
    BASE_NONE,
    command_from_solution,
    run_tick,
)
from vendemmia.control.compiled.tick_table import TickTable
from vendemmia.control.engine import LEVEL_NAMES, TickResult
from vendemmia.control.hierarchy import TickTasks
from vendemmia.hqp import HierarchicalSolver, HqpResult, Level
from vendemmia.hqp.compiled_check import CheckBuffers, CompiledCheck
from vendemmia.tasks.rows import VelocityBox
from vendemmia.types import TARGET_SIZE, ArmMode, EndEffectorTarget
from vendemmia.validation import FloatArray

__all__ = ["CompiledEngine"]


class CompiledEngine(HoldsAddresses):
    """The compiled tick (module docstring).

    Args:
        tasks: the hierarchy's tasks (their parameters are copied here).
        solver: the cascade's solver, on the variable u (``tasks.n_u`` entries).
    """

    def __init__(self, tasks: TickTasks, solver: HierarchicalSolver) -> None:
        self.tasks = tasks
        self.solver = solver
        self.kinematics = kin = tasks.kinematics
        n, n_u, arms = kin.n, tasks.n_u, len(kin.tcp_site_ids)
        self._n, self._arms = n, arms
        self._check = CompiledCheck(solver, LEVEL_NAMES)
        # Constant inputs, from the task objects.
        adm, lim = tasks.admittance, kin.limits
        g = adm.gains
        base = tasks.base
        constants = {
            "gains": np.array([g.mass, adm.inertia_rate, g.damping, g.stiffness,
                               adm.row_scale]),
            "limits": np.array([lim.position_lower, lim.position_upper, lim.velocity_lower,
                                lim.velocity_upper, tasks.joint_limits.gain]),
            "nominal": tasks.posture.nominal.copy(),
            "bounded": tasks.posture.bounded.astype(np.int8),
            "posture_rows": tasks.posture_rows_with_gaze,
            "scalars": np.array([tasks.posture.gain, tasks.gaze.gain, tasks.gaze_weight]),
            "base": (np.array([BASE_NONE, 0, 0, 0], dtype=np.int64) if base is None else
                     np.array([base.x_index, base.y_index, base.yaw_index, base.forward_index],
                              dtype=np.int64)),
            "kept": np.arange(n, dtype=np.int64) if base is None else base.kept,
        }
        self._base, self._kept = constants["base"], constants["kept"]
        # Readings, the assembled hierarchy and the results.
        self._readings = {
            "q": np.zeros(n), "qdot": np.zeros(n), "wrenches": np.zeros((arms, 6)),
            "gaze_target": np.zeros(3), "hand_guided": np.zeros(arms, dtype=np.int8),
            "targets": np.zeros((arms, TARGET_SIZE)),
        }
        self._previous_twists = np.zeros((arms, 6))  # of the previous command
        self._measured_twists = np.zeros((arms, 6))  # J q̇ of a measured q̇
        self._work = {
            "jacobian": np.zeros((6 * arms, n)), "q_rows": np.zeros((2 + n, n)),
            "rows": np.zeros((6 * arms + 2 + n, n_u)), "row_targets": np.zeros(6 * arms + 2 + n),
            "box": np.zeros((5, n)), "offsets": np.array([0, 6 * arms, 6 * arms], dtype=np.int64),
            "qdot_command": np.zeros(n), "twists": np.zeros((arms, 6)),
            "poses": np.zeros((arms, 12)), "relaxation": np.zeros(1),
        }
        self._constants = constants
        self._packed_from: list[EndEffectorTarget | None] = [None] * arms
        self._table: TickTable | None = None
        self._solved = False

    def _new_table(self, check: CheckBuffers) -> TickTable:
        """A table of every buffer of the tick, with the solver's check buffers ``check``."""
        kin = self.kinematics
        buffers = {
            **self._readings, **self._constants, **self._work,
            # v_p of Eq. 20: the previous command's twists, or J q̇ from a measured q̇.
            "previous_twists": (self._previous_twists, self._measured_twists),
            "qpos": kin.qpos, "qpos_index": kin.qpos_index,
            "jacobian_sites": kin.jacobian_sites, "jacobians": kin.jacobians,
            "dof_index": kin.dof_index, "site_xpos": kin.site_xpos,
            "site_xmat": kin.site_xmat, "tcp_sites": kin.tcp_site_ids,
            **check._asdict(),
        }
        head = self.tasks.head_site
        return TickTable(buffers, kin.model, kin.data, -1 if head is None else head)

    def forget_motion(self) -> None:
        self._previous_twists.fill(0.0)

    def warm_up(self, q: FloatArray) -> None:
        """Run both paths of a tick once at ``q`` and forget them: the compiled kernels load
        (or compile, the first time on a machine) here rather than in the first real tick."""
        arms = self._arms
        pose_targets = [None] * arms
        for _ in range(2):  # the first leaves the check no guess: the second settles
            self.tick(q, None, np.zeros((arms, 6)), pose_targets,
                      [ArmMode.HAND_GUIDING] * arms, None)
        work = self._work
        m = int(work["offsets"][-1])
        self._command(self._check.result(0, work["rows"][:m], work["row_targets"][:m],
                                         work["offsets"], work["box"][0, : self.tasks.n_u],
                                         work["box"][1, : self.tasks.n_u], 0.0))
        self.solver.reset(free_guess_levels=len(LEVEL_NAMES))  # as a fresh controller
        self.forget_motion()
        self._solved = False

    @property
    def last_problem(self) -> tuple[tuple[Level, ...], VelocityBox] | None:
        if not self._solved:
            return None
        work, n_u = self._work, self.tasks.n_u
        rows, targets, offsets, box = (work["rows"], work["row_targets"], work["offsets"],
                                       work["box"])
        levels = tuple(
            Level(name, eq_matrix=rows[a:b].copy(), eq_target=targets[a:b].copy())
            for name, a, b in zip(LEVEL_NAMES, offsets[:-1], offsets[1:], strict=True)
        )
        return levels, VelocityBox(box[0, :n_u].copy(), box[1, :n_u].copy(), box[4].copy())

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
        table = self._prepare(q, qdot, wrenches, targets, modes, gaze_target)
        start = perf_counter()
        m = run_tick(table.table, self.solver.regularization, self.solver.hold_tolerance)
        elapsed = perf_counter() - start
        self._solved = m >= 0
        if m < 0:
            return TickResult(np.zeros(self._n), np.zeros((0, 12)), np.zeros((self._arms, 6)),
                              0.0, None, BAD_READING_FIELDS[m])
        work = self._work
        certified = int(table.table[table.scalar_slot("certified_out")])
        result = self._check.result(certified, work["rows"][:m], work["row_targets"][:m],
                                    work["offsets"], work["box"][0, : self.tasks.n_u],
                                    work["box"][1, : self.tasks.n_u], elapsed)
        if self._check.settled(certified):  # q̇ and J q̇ computed in the compiled call
            command, twists = work["qdot_command"].copy(), work["twists"].copy()
        else:
            command, twists = self._command(result)
        self._previous_twists[:] = twists
        return TickResult(command, work["poses"].copy(), twists,
                          float(work["relaxation"][0]), result)

    def _prepare(self, q: FloatArray, qdot: FloatArray | None, wrenches: FloatArray,
                 targets: Sequence[EndEffectorTarget | None], modes: Sequence[ArmMode],
                 gaze_target: FloatArray | None) -> TickTable:
        """Copy the tick's inputs into the buffers; return the table that points at them."""
        readings = self._readings
        readings["q"][:] = q
        readings["wrenches"][:] = wrenches
        measured = qdot is not None
        if measured:
            readings["qdot"][:] = qdot
        gaze = gaze_target is not None and self.tasks.head_site is not None
        if gaze:
            readings["gaze_target"][:] = gaze_target
        hand_guided, packed = readings["hand_guided"], readings["targets"]
        for k, (mode, target) in enumerate(zip(modes, targets, strict=True)):
            hand_guided[k] = mode is ArmMode.HAND_GUIDING
            # Targets are immutable: the same object has the same numbers, packed already.
            if target is not None and target is not self._packed_from[k]:
                packed[k] = target.packed
                self._packed_from[k] = target
        check, changed = self._check.buffers()
        table = self._table
        if table is None or changed:
            table = self._table = self._new_table(check)
        table.set_length("qdot", self._n if measured else 0)
        table.use("previous_twists", 1 if measured else 0)
        table.set_length("gaze_target", 3 if gaze else 0)
        return table

    def _command(self, result: HqpResult) -> tuple[FloatArray, FloatArray]:
        """q̇ = T u and the TCP twists J q̇ for the cascade's solution u."""
        command = np.empty(self._n)
        twists = np.empty((self._arms, 6))
        command_from_solution(result.x, self._readings["q"], self._base, self._kept,
                              self._work["jacobian"], command, twists)
        return command, twists

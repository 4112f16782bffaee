"""The compiled tick engine: the reference engine's tick in one compiled call.

:class:`CompiledEngine` computes what :class:`~vendemmia.control.reference.ReferenceEngine`
computes (``tests/test_control_engines.py`` holds them within 1e-9) at 1/4–1/7 of its cost:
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

_HAND_GUIDING = ArmMode.HAND_GUIDING  # (a module constant: an Enum member's lookup costs 10×)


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
        adm, lim = tasks.admittance, tasks.joint_limits.limits
        g = adm.gains
        base = tasks.base
        constants = {
            "gains": np.array([g.mass, adm.inertia_rate, g.damping, g.stiffness,
                               adm.row_scale]),
            "limits": np.array([lim.position_lower, lim.position_upper, lim.velocity_lower,
                                lim.velocity_upper, tasks.joint_limits.gain]),
            "nominal": tasks.posture.nominal.copy(),
            "pulled": tasks.posture.pulled.astype(np.int8),
            "posture_rows": tasks.posture_rows_with_gaze,
            "scalars": np.array([tasks.posture.gain, tasks.gaze.gain, tasks.gaze_weight]),
            "base": (np.array([BASE_NONE, 0, 0, 0], dtype=np.int64) if base is None else
                     np.array([base.x_index, base.y_index, base.yaw_index, base.forward_index],
                              dtype=np.int64)),
            "kept": np.arange(n, dtype=np.int64) if base is None else base.kept,
        }
        self._base, self._kept = constants["base"], constants["kept"]
        # Readings, the assembled hierarchy and the results.
        self._q, self._qdot, self._gaze = np.zeros(n), np.zeros(n), np.zeros(3)
        self._wrenches = np.zeros((arms, 6))
        self._hand_guided = np.zeros(arms, dtype=np.int8)
        self._targets = np.zeros((arms, TARGET_SIZE))
        self._previous_twists = np.zeros((arms, 6))  # of the previous command
        self._measured_twists = np.zeros((arms, 6))  # J q̇ of a measured q̇
        # The results of a tick the check settles, written by the compiled call.
        self._results = {
            "qdot_command": np.zeros(n), "twists": np.zeros((arms, 6)),
            "poses": np.zeros((arms, 12)), "relaxation": np.zeros(1),
        }
        self._work = {
            "jacobian": np.zeros((6 * arms, n)), "q_rows": np.zeros((2 + n, n)),
            "rows": np.zeros((6 * arms + 2 + n, n_u)), "row_targets": np.zeros(6 * arms + 2 + n),
            "box": np.zeros((5, n)), "offsets": np.array([0, 6 * arms, 6 * arms], dtype=np.int64),
        }
        self._buffers = {
            **constants, **self._work, **self._results,
            "q": self._q, "qdot": self._qdot, "wrenches": self._wrenches,
            "gaze_target": self._gaze, "hand_guided": self._hand_guided,
            "targets": self._targets,
            # v_p of Eq. 20: the previous command's twists, or J q̇ from a measured q̇.
            "previous_twists": (self._previous_twists, self._measured_twists),
        }
        box = self._work["box"]
        self._box_u = (box[0, :n_u], box[1, :n_u])
        self._packed_from: list[EndEffectorTarget | None] = [None] * arms
        self._table: TickTable | None = None
        self._solved = False

    def _new_table(self, check: CheckBuffers) -> TickTable:
        """A table of every buffer of the tick, with the solver's check buffers ``check``."""
        kin = self.kinematics
        buffers = {
            **self._buffers, **check._asdict(),
            "qpos": kin.qpos, "qpos_index": kin.qpos_index,
            "jacobian_sites": kin.jacobian_sites, "jacobians": kin.jacobians,
            "dof_index": kin.dof_index, "site_xpos": kin.site_xpos,
            "site_xmat": kin.site_xmat, "tcp_sites": kin.tcp_site_ids,
        }
        head = self.tasks.head_site
        table = TickTable(buffers, kin.model, kin.data, -1 if head is None else head)
        # The entries a tick rewrites (see _prepare), and where its second result goes.
        self._qdot_length = table.address_slot("qdot") + 1
        self._gaze_length = table.address_slot("gaze_target") + 1
        self._twists_address = table.address_slot("previous_twists")
        self._previous_address, self._measured_address = table.addresses("previous_twists")
        self._certified_slot = table.scalar_slot("certified_out")
        return table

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
        self._command(self._cascade(int(self._work["offsets"][-1])))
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
        cells = self._prepare(q, qdot, wrenches, targets, modes, gaze_target)
        solver = self.solver
        start = perf_counter()
        m = run_tick(cells, solver.regularization, solver.hold_tolerance)
        elapsed = perf_counter() - start
        self._solved = m >= 0
        if m < 0:
            return TickResult(np.zeros(self._n), np.zeros((0, 12)), np.zeros((self._arms, 6)),
                              0.0, None, BAD_READING_FIELDS[m])
        results = self._results
        check = self._check
        if check.settled(int(cells[self._certified_slot])):
            result = check.certified_result(elapsed)
            command, twists = results["qdot_command"].copy(), results["twists"].copy()
        else:
            result = self._cascade(m)
            command, twists = self._command(result)
        self._previous_twists[...] = twists
        return TickResult(command, results["poses"].copy(), twists,
                          results["relaxation"].item(0), result)

    def _cascade(self, m: int) -> HqpResult:
        """The DAQP cascade on the assembled hierarchy of ``m`` rows."""
        work = self._work
        return self._check.cascade_result(work["rows"][:m], work["row_targets"][:m],
                                          work["offsets"], *self._box_u)

    def _prepare(self, q: FloatArray, qdot: FloatArray | None, wrenches: FloatArray,
                 targets: Sequence[EndEffectorTarget | None], modes: Sequence[ArmMode],
                 gaze_target: FloatArray | None) -> np.ndarray:
        """Copy the tick's inputs into the buffers; return the table that points at them."""
        self._q[...] = q
        self._wrenches[...] = wrenches
        if qdot is not None:
            self._qdot[...] = qdot
        gaze = gaze_target is not None and self.tasks.head_site is not None
        if gaze:
            self._gaze[...] = gaze_target
        hand_guided, packed, packed_from = self._hand_guided, self._targets, self._packed_from
        for k in range(self._arms):
            hand_guided[k] = modes[k] is _HAND_GUIDING
            target = targets[k]
            # Targets are immutable: the same object has the same numbers, packed already.
            if target is not None and target is not packed_from[k]:
                packed[k] = target.packed
                packed_from[k] = target
        check, changed = self._check.buffers()
        if self._table is None or changed:
            self._table = self._new_table(check)
        # The entries that follow the inputs: a reading not given has length 0.
        cells = self._table.table
        cells[self._qdot_length] = 0 if qdot is None else self._n
        cells[self._gaze_length] = 3 if gaze else 0
        cells[self._twists_address] = (self._previous_address if qdot is None
                                       else self._measured_address)
        return cells

    def _command(self, result: HqpResult) -> tuple[FloatArray, FloatArray]:
        """q̇ = T u and the TCP twists J q̇ for the cascade's solution u."""
        command = np.empty(self._n)
        twists = np.empty((self._arms, 6))
        command_from_solution(result.x, self._q, self._base, self._kept,
                              self._work["jacobian"], command, twists)
        return command, twists

"""The solver's active-set check run from a caller's compiled code (a control tick).

A compiled control tick assembles an all-equality hierarchy in its own buffers and can run
the solver's exact active-set check (:mod:`vendemmia.hqp.active_set`) in the same compiled
call, before returning to Python. This module is that handshake, in one object:

1. :meth:`CompiledCheck.buffers` gives the solver's arrays the check reads and writes (the
   clamped box, the guessed active sets, the levels' solutions and norms) and says whether
   they are new since the last call (after :meth:`HierarchicalSolver.reset`), so that the
   caller points its compiled code at them again;
2. the caller's compiled code calls :func:`certify_in_place` on them;
3. :meth:`CompiledCheck.settled` says whether it settled every level; the
   :class:`~vendemmia.hqp.HqpResult` is then :meth:`CompiledCheck.certified_result`, else
   :meth:`CompiledCheck.cascade_result`, the DAQP cascade's on the same stacked rows (the
   check not run twice). The first tick after the solver's reset goes to the cascade, as
   :meth:`HierarchicalSolver.solve` does: its result is then the same.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vendemmia.hqp.active_set import clamp_and_certify as certify_in_place
from vendemmia.hqp.result import HqpResult
from vendemmia.hqp.solver import CheckBuffers, HierarchicalSolver
from vendemmia.validation import FloatArray

__all__ = ["CheckBuffers", "CompiledCheck", "certify_in_place"]


class CompiledCheck:
    """The handshake of the module docstring for one hierarchy shape.

    Args:
        solver: the solver whose check and cascade are used.
        names: the levels' names, highest priority first.
    """

    def __init__(self, solver: HierarchicalSolver, names: Sequence[str]) -> None:
        self.solver = solver
        self.names = tuple(names)
        self._given: CheckBuffers | None = None
        self._guessed = False

    def buffers(self) -> tuple[CheckBuffers, bool]:
        """The check's arrays, and True when they are not the ones returned last time."""
        h = len(self.names)
        # With no active sets from an earlier solve there is nothing to check: the next
        # result is the cascade's, as in HierarchicalSolver.solve.
        self._guessed = self.solver.has_guess(h)
        current = self.solver.check_buffers(h)
        changed = current is not self._given
        self._given = current
        return current, changed

    def settled(self, certified: int) -> bool:
        """Whether :func:`certify_in_place`, having certified ``certified`` levels, settled
        the hierarchy: its solution in the buffers is the result (:meth:`certified_result`);
        otherwise :meth:`cascade_result` solves it. False after the solver's reset, before
        which there were no active sets to check: that tick is the cascade's, as in
        :meth:`HierarchicalSolver.solve`."""
        return certified == len(self.names) and self._guessed

    def certified_result(self, check_time_s: float) -> HqpResult:
        """The result of a hierarchy the check settled in ``check_time_s`` seconds."""
        return self.solver.certified_result(self.names, check_time_s / len(self.names))

    def cascade_result(self, rows: FloatArray, targets: FloatArray, offsets: np.ndarray,
                       lower: FloatArray, upper: FloatArray) -> HqpResult:
        """The DAQP cascade's solution of ``rows x = targets`` (level ``i`` the rows
        ``offsets[i]:offsets[i + 1]``) under ``lower ≤ x ≤ upper`` (the check not run
        again)."""
        return self.solver.solve_stacked(rows, targets, offsets, self.names, lower, upper,
                                         check=False)

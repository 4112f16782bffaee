"""The DAQP model and preallocated buffers of one level index of the cascade.

Each level index of :class:`~vendemmia.hqp.HierarchicalSolver` owns a workspace: its model is
updated in place (and so warm-started from its previous active set) while the level's
dimensions are unchanged, and set up again when they change. A workspace also remembers how
the fallbacks last had to treat its level (widened holds, DAQP's proximal mode) and for how
many solves in a row that has worked (see :mod:`vendemmia.hqp.fallbacks`).
"""

from __future__ import annotations

import math

import daqp
import numpy as np

__all__ = ["CALM_SOLVES", "Workspace"]

#: Solves in a row that must succeed with widened holds (or in the proximal mode) before a
#: tenfold thinner band (or the plain mode) is tried again.
CALM_SOLVES = 50


class Workspace:
    """The DAQP model and the preallocated buffers of one level index."""

    __slots__ = (
        "aug",
        "calm",
        "cols",
        "diagonal",
        "eps",
        "grad",
        "gram",
        "hess",
        "key",
        "model",
        "proximal",
        "rows",
        "sense",
        "widen",
    )

    def __init__(self) -> None:
        self.key: tuple[int, int, int, int] | None = None
        self.model: daqp.Model | None = None
        self.widen = 1.0  # the holds of this level are widened to widen × δ
        self.proximal = False  # the model is in DAQP's proximal mode
        self.calm = 0  # solves in a row that succeeded with that widening or mode

    def note_success(self) -> None:
        """Count a solve that succeeded: after ``CALM_SOLVES`` in a row with widened holds
        or in the proximal mode, try thinner holds and the plain mode again."""
        if self.widen > 1.0 or self.proximal:
            self.calm += 1
            if self.calm >= CALM_SOLVES:
                self.widen = max(1.0, self.widen / 10.0)
                if self.proximal:
                    self.proximal = False
                    self.model = None
                self.calm = 0

    def allocate(
        self, n: int, n_eq: int, n_ineq: int, n_held: int, n_stiff: int, regularization: float
    ) -> None:
        """Allocate the buffers for a level of these dimensions and fill their constant parts;
        the DAQP model is set up afresh on the next solve."""
        n_z = n + n_ineq
        self.key = (n_eq, n_ineq, n_held, n_stiff)
        self.model = None
        self.widen = 1.0
        self.proximal = False
        self.calm = 0
        # [√ε I, 0; A, -b; Â_stiff, -ĉ_stiff]: its Gram product is [H; f] in one matmul.
        self.aug = np.zeros((n + n_eq + n_stiff, n + 1))
        self.aug[:n, :n] = math.sqrt(regularization) * np.eye(n)
        self.eps = regularization  # the Tikhonov weight in aug
        # A view on the diagonal of the √ε I block (aug has n + 1 columns).
        self.diagonal = self.aug.reshape(-1)[: n * (n + 2) : n + 2]
        self.cols = self.aug[:, :n]
        self.gram = np.empty((n + 1, n))
        if n_ineq:
            self.hess = np.zeros((n_z, n_z))
            self.hess[n:, n:] = np.eye(n_ineq)
            self.grad = np.zeros(n_z)
            # Constraint rows: the held rows (no slack), then the level's own rows [C, I].
            self.rows = np.zeros((n_held + n_ineq, n_z))
            self.rows[n_held:, n:] = np.eye(n_ineq)
        self.sense = np.zeros(n + n_held + n_ineq, dtype=np.intc)

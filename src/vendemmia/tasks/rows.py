"""What a task produces: rows of the hierarchy (paper Eq. 4) or a box on q̇."""

from __future__ import annotations

from typing import NamedTuple

from vendemmia.validation import FloatArray


class EqualityRows(NamedTuple):
    """Rows ``matrix @ q̇ = target`` of one task, solved in least squares at their level."""

    matrix: FloatArray
    target: FloatArray


class VelocityBox(NamedTuple):
    """Hard bounds ``lower ≤ q̇ ≤ upper`` (rad/s or m/s) and how they were obtained.

    Attributes:
        lower, upper: the bounds handed to the solver (always ``lower ≤ upper``).
        relaxation: per joint, how far (rad/s or m/s) the CBF bound of Eq. 11 had to be moved
            to fit inside the velocity limits — the slack of the primary task. Non-zero only
            when a joint is outside its position range.
    """

    lower: FloatArray
    upper: FloatArray
    relaxation: FloatArray

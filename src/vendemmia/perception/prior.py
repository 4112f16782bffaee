"""Where the peduncle should be when it is not seen: above the bunch's top.

A bunch hangs from its peduncle, which hangs (nearly) vertically from the cane: the peduncle
starts at the top of the rachis and goes up by a typical length. From the bunch estimate
(its top, pushed back to the bunch's axis), the predicted peduncle middle is
``top + ½ · TYPICAL_LENGTH · ẑ`` and the predicted cut point
``top + (TYPICAL_LENGTH − CUT_BELOW_TOP) · ẑ``. Their uncertainty combines the spread of
peduncle lengths, the bunch top's own error (the top berries may be hidden by a leaf) and the
bunch's width (the axis position).
"""

from __future__ import annotations

import numpy as np

from vendemmia.perception.localisation import CUT_BELOW_TOP
from vendemmia.perception.types import BunchEstimate, PredictedPeduncle
from vendemmia.validation import as_positive

TYPICAL_LENGTH = 0.072   # m, a typical peduncle (cane to the top of the rachis)
LENGTH_SIGMA = 0.012     # m
TOP_SIGMA = 0.015        # m, the bunch top's vertical error
AXIS_SIGMA = 0.02        # m, the bunch axis' horizontal error


def predict_peduncle(bunch: BunchEstimate, length: float = TYPICAL_LENGTH
                     ) -> PredictedPeduncle:
    """The predicted peduncle of ``bunch`` (see module docstring)."""
    length = as_positive("length", length)
    up = np.array([0.0, 0.0, 1.0])
    top = np.asarray(bunch.top, dtype=float)
    middle = top + 0.5 * length * up
    cut = top + max(length - CUT_BELOW_TOP, 0.0) * up
    horizontal = AXIS_SIGMA + 0.1 * float(max(bunch.extent[0], bunch.extent[1]))
    vertical = float(np.hypot(LENGTH_SIGMA, TOP_SIGMA))
    cov = np.diag([horizontal**2, horizontal**2, vertical**2])
    return PredictedPeduncle(middle, cut, cov)

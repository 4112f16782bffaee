"""The library's own exception hierarchy.

Every error raised on bad input names the offending field, so that a caller can tell which
argument to fix without reading the traceback.
"""

from __future__ import annotations


class VendemmiaError(Exception):
    """Base class of every error raised by vendemmia."""


class InputError(VendemmiaError, ValueError):
    """An argument has the wrong shape, a non-finite value or is out of range.

    Attributes:
        field: name of the offending argument or field.
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


class ConfigurationError(VendemmiaError, ValueError):
    """A model, a robot description or a set of parameters is inconsistent."""


class SolverError(VendemmiaError, RuntimeError):
    """The quadratic-programming solver could not produce a solution."""


class SimulationError(VendemmiaError, RuntimeError):
    """The simulated world reached an invalid state (e.g. diverging physics)."""

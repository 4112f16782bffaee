"""The shared controller: the hierarchy of tasks solved every tick."""

from vendemmia.control.config import ControllerConfig
from vendemmia.control.controller import SharedController
from vendemmia.control.output import ControlOutput, ControlStatus
from vendemmia.control.wrench import WrenchBank, WrenchProcessor

__all__ = [
    "ControlOutput",
    "ControlStatus",
    "ControllerConfig",
    "SharedController",
    "WrenchBank",
    "WrenchProcessor",
]

"""vendemmia: perception-driven shared control for a dual-arm mobile harvesting robot.

The package follows the architecture of Palmieri et al., "Perception-Driven Shared Control
Architecture for Agricultural Robots Performing Harvesting Tasks": a strict-priority (HQP)
velocity controller whose secondary task switches between an admittance behaviour
(autonomous) and a hand-guiding behaviour (the operator leads), driven by perception.
"""

from vendemmia.kernel_cache import register as _register_kernel_cache

_register_kernel_cache()  # before any compiled kernel is defined (see kernel_cache)

from vendemmia.errors import (  # noqa: E402
    ConfigurationError,
    InputError,
    SimulationError,
    SolverError,
    VendemmiaError,
)

__all__ = [
    "ConfigurationError",
    "InputError",
    "SimulationError",
    "SolverError",
    "VendemmiaError",
]

__version__ = "0.1.0"

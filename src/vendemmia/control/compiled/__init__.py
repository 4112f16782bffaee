"""The compiled tick engine: the hierarchy assembled, checked and solved in one compiled call.

:class:`CompiledEngine` (``engine.py``) owns the buffers; ``tick_table.py`` declares them once
and hands them to compiled code as one table; ``assembly.py`` is the compiled tick itself.
Importing this package loads MuJoCo's C library for the compiled kinematics
(:mod:`vendemmia.robot.compiled_kinematics`), a :class:`~vendemmia.ConfigurationError` where
it cannot be found.
"""

from vendemmia.control.compiled.engine import CompiledEngine

__all__ = ["CompiledEngine"]

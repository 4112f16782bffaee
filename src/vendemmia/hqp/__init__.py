"""Strict-priority hierarchical quadratic programming (paper Eq. 4).

:class:`Level` describes one priority level, :class:`HierarchicalSolver` solves the cascade
with DAQP and returns an :class:`HqpResult` with one :class:`LevelReport` per level.
"""

from vendemmia.hqp.level import Level
from vendemmia.hqp.result import HqpResult, LevelReport, LevelStatus
from vendemmia.hqp.solver import HierarchicalSolver

__all__ = ["HierarchicalSolver", "HqpResult", "Level", "LevelReport", "LevelStatus"]

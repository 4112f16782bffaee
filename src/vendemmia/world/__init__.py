"""The simulated vineyard world: scene generation, MuJoCo simulation, sensors, operator.

Headless by default (EGL, OSMesa fallback). The world knows nothing of the controller or of
perception; ground truth is available only through :meth:`VineyardSim.ground_truth` and
the segmentation renders, for evaluation.
"""

from vendemmia.world.scenario import SCENARIO_NAMES, Scenario, SceneSpec, generate_scene
from vendemmia.world.simulation import CAMERAS, VineyardSim, WorldConfig
from vendemmia.world.state import RobotCommand, WorldState, WristReadings

__all__ = [
    "CAMERAS",
    "SCENARIO_NAMES",
    "RobotCommand",
    "Scenario",
    "SceneSpec",
    "VineyardSim",
    "WorldConfig",
    "WorldState",
    "WristReadings",
    "generate_scene",
]

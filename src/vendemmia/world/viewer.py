"""Optional interactive viewer (needs a display); ``mujoco.viewer`` is imported lazily."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

from vendemmia.errors import ConfigurationError
from vendemmia.world.simulation import VineyardSim
from vendemmia.world.state import RobotCommand, WorldState


def display_available() -> bool:
    """Whether an X11 or Wayland display seems to exist."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def run_viewer(
    sim: VineyardSim,
    control_tick: Callable[[WorldState], RobotCommand] | None = None,
    duration: float | None = None,
) -> None:
    """Step ``sim`` in real time in MuJoCo's passive viewer until closed (or ``duration``)."""
    if not display_available():
        raise ConfigurationError("viewer: no display (set DISPLAY); rendering stays headless")
    import mujoco.viewer  # lazily: it needs GLFW and a display

    state = sim.state()
    with mujoco.viewer.launch_passive(sim.model, sim.data) as handle:
        start = time.perf_counter()
        while handle.is_running():
            cmd = control_tick(state) if control_tick is not None else RobotCommand.zero()
            state = sim.step(cmd)
            handle.sync()
            lag = sim.time - (time.perf_counter() - start)
            if lag > 0:
                time.sleep(lag)
            if duration is not None and sim.time >= duration:
                break

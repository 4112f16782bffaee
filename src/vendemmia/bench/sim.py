"""``vendemmia bench sim``: the world's real-time factor with the harvest's own loop.

The control figure is the harvest loop itself (:class:`vendemmia.mission.harvest.Harvest`):
raw wrist readings → :class:`~vendemmia.control.wrench.WrenchBank` → the state machine and
the trajectory → :class:`~vendemmia.control.SharedController` → world step, timed tick by
tick from the end of the head scan (the arm reaching for its first bunch) for ``seconds`` of
simulated time; the ticks on which perception ran (rendering a camera) are left out, their
cost is the RGB-D figure.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

from vendemmia.mission.harvest import Harvest
from vendemmia.world.benchmark import run_sim_benchmark

PHYSICS_RTF_TARGET = 20.0
RGBD_MS_TARGET = 20.0


def _timed(spent: list[float], call: Callable[..., Any]) -> Callable[..., Any]:
    """``call``, adding the wall time of each call to ``spent[0]``."""
    def timed(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        result = call(*args, **kwargs)
        spent[0] += time.perf_counter() - start
        return result
    return timed


def harvest_loop_step(seconds: float = 4.0, repeats: int = 5, scenario: str = "multi",
                      seed: int = 0) -> dict[str, float]:
    """Mean wall time of one harvest tick (world + control + mission), median of
    ``repeats`` runs (see the module docstring), and of its parts within the same ticks: the
    world's step, the controller's tick, and the rest (wrench processing, the state machine,
    the trajectory's sample, the loop's checks)."""
    runs = []
    for _ in range(repeats):
        harvest = Harvest(scenario, seed)
        while not harvest.machine.history and not harvest.finished:  # the head scan
            harvest.step()
        world, controller = [0.0], [0.0]
        harvest.sim.step = _timed(world, harvest.sim.step)  # type: ignore[method-assign]
        harvest.controller.tick = _timed(  # type: ignore[method-assign]
            controller, harvest.controller.tick)
        end = harvest.time + seconds
        total = 0.0
        ticks = 0
        while harvest.time < end and not harvest.finished:
            shots = len(harvest.observers.shots)
            before = world[0], controller[0]
            start = time.perf_counter()
            harvest.step()
            elapsed = time.perf_counter() - start
            if len(harvest.observers.shots) == shots:
                total += elapsed
                ticks += 1
            else:  # a perception tick: its parts are left out too
                world[0], controller[0] = before
        harvest.close()
        runs.append((total / ticks, world[0] / ticks, controller[0] / ticks))
    step = statistics.median(run[0] for run in runs)
    world_us = statistics.median(run[1] for run in runs) * 1e6
    controller_us = statistics.median(run[2] for run in runs) * 1e6
    return {"control_loop_step_us": step * 1e6, "control_loop_rtf": 0.002 / step,
            "control_loop_world_us": world_us, "control_loop_controller_us": controller_us,
            "control_loop_rest_us": step * 1e6 - world_us - controller_us}


def run_full_sim_benchmark(seconds: float = 4.0) -> dict[str, Any]:
    """World figures (physics, physics + control, rendering) with the real control tick."""
    figures: dict[str, Any] = dict(run_sim_benchmark(None, sim_seconds=seconds))
    figures.update(harvest_loop_step(seconds))
    figures["physics_rtf_target"] = PHYSICS_RTF_TARGET
    figures["rgbd_ms_target"] = RGBD_MS_TARGET
    return figures


def format_sim_benchmark(figures: dict[str, Any]) -> str:
    """Human-readable summary."""
    return "\n".join(
        [
            f"simulation, scene with {int(figures['bunches'])} bunches (nv = "
            f"{int(figures['nv'])}), dt = {figures['dt'] * 1e3:.0f} ms, "
            f"{int(figures['steps'])} steps per run",
            f"  bare mj_step:           {figures['mujoco_step_us']:7.1f} us/step, "
            f"real-time factor {figures['mujoco_rtf']:.1f}x",
            f"  world step (physics):   {figures['world_step_us']:7.1f} us/step, "
            f"real-time factor {figures['physics_rtf']:.1f}x (target >= "
            f"{figures['physics_rtf_target']:.0f}x)",
            f"  harvest loop (world + control + mission): "
            f"{figures['control_loop_step_us']:7.1f} us/step, "
            f"real-time factor {figures['control_loop_rtf']:.1f}x (target >= "
            f"{figures['physics_rtf_target']:.0f}x)",
            f"    of which world {figures['control_loop_world_us']:.1f} us, controller "
            f"{figures['control_loop_controller_us']:.1f} us, the rest (wrenches, state "
            f"machine, trajectory, checks) {figures['control_loop_rest_us']:.1f} us",
            f"  RGB-D 640x480: {figures['rgbd_ms_640x480']:.1f} ms with depth noise, "
            f"{figures['rgbd_clean_ms_640x480']:.1f} ms clean (target <= "
            f"{figures['rgbd_ms_target']:.0f} ms)",
            f"  RGB-D 320x240: {figures['rgbd_ms_320x240']:.1f} ms with depth noise, "
            f"{figures['rgbd_clean_ms_320x240']:.1f} ms clean",
            f"  RGB-D 640x480, the vineyard's look and stereo depth: "
            f"{figures['rgbd_vineyard_ms_640x480']:.1f} ms with depth noise, "
            f"{figures['rgbd_vineyard_clean_ms_640x480']:.1f} ms clean",
        ]
    )

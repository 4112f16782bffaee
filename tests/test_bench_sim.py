"""The world benchmark measures what it says, with the harvest's own loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vendemmia.bench.sim import harvest_loop_step
from vendemmia.mission.harvest import Harvest
from vendemmia.world.benchmark import run_sim_benchmark

REQUIRED = {"physics_rtf", "rgbd_ms_640x480", "rgbd_ms_320x240"}


def test_short_benchmark_gives_consistent_figures():
    # Timings are not compared here (the machine is shared): only what each figure is.
    figures = run_sim_benchmark(None, sim_seconds=0.1, repeats=1, frames=2)
    assert REQUIRED <= figures.keys()
    timed = {"mujoco_rtf", "mujoco_step_us", "world_step_us", "rgbd_clean_ms_640x480",
             "rgbd_clean_ms_320x240", "rgbd_vineyard_ms_640x480",
             "rgbd_vineyard_clean_ms_640x480", *REQUIRED}
    assert all(math.isfinite(figures[key]) and figures[key] > 0 for key in timed)
    assert figures["steps"] == 50 and figures["dt"] == 0.002
    loop = harvest_loop_step(seconds=0.1, repeats=1, scenario="visible")
    assert loop["control_loop_step_us"] > 0
    assert loop["control_loop_rtf"] == pytest.approx(0.002 / (loop["control_loop_step_us"] * 1e-6))
    # The world's step and the controller's tick are timed within the same ticks: each
    # costs something, and together less than the whole tick.
    world, controller = loop["control_loop_world_us"], loop["control_loop_controller_us"]
    assert world > 0 and controller > 0 and loop["control_loop_rest_us"] > 0


def _left_tool_path(push: bool) -> np.ndarray:
    """The left TCP after 1000 and 2000 ticks of a harvest, pushed along +x by 10 N for the
    first 1000 (or not), relative to where it started."""
    harvest = Harvest("visible", 2)
    sim = harvest.sim
    start = sim.data.site("left_tcp").xpos.copy()
    if push:
        sim.push("left", np.array([10.0, 0.0, 0.0]))
    out = []
    for _ in range(2):
        for _ in range(1000):
            harvest.step()
        out.append(sim.data.site("left_tcp").xpos - start)
        sim.clear_pushes()
    harvest.close()
    return np.array(out)


def test_the_harvest_loop_is_compliant_and_comes_back():
    # The loop's tick is the real one (readings → wrench processing → controller): a 10 N
    # push on the idle arm moves its tool by f/K_P = 12.5 mm (autonomous mode, Eq. 24) more
    # than in the same harvest unpushed (deterministic), and once the push is gone the
    # spring brings it back. The joints' velocity servos are proportional: held against the
    # push's torque they lag their command, and the tool gives up to ≈ 20 % more.
    moved = _left_tool_path(True) - _left_tool_path(False)
    assert 0.0120 < moved[0, 0] < 0.0125 * 1.2 and np.abs(moved[0, 1:]).max() < 0.003
    assert np.abs(moved[1]).max() < 0.002

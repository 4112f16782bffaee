"""The world benchmark measures what it says, with the real control tick in the loop."""

from __future__ import annotations

import math

import numpy as np

from vendemmia.bench.sim import harvest_control_tick
from vendemmia.world.benchmark import run_sim_benchmark
from vendemmia.world.simulation import VineyardSim
from vendemmia.world.state import RobotCommand

REQUIRED = {"physics_rtf", "control_loop_rtf", "rgbd_ms_640x480", "rgbd_ms_320x240"}


def test_short_benchmark_gives_consistent_figures():
    # Timings are not compared here (the machine is shared): only what each figure is.
    figures = run_sim_benchmark(harvest_control_tick(), sim_seconds=0.1, repeats=1,
                                frames=2)
    assert REQUIRED <= figures.keys()
    timed = {"mujoco_rtf", "mujoco_step_us", "world_step_us", "control_loop_step_us",
             "rgbd_clean_ms_640x480", "rgbd_clean_ms_320x240", *REQUIRED}
    assert all(math.isfinite(figures[key]) and figures[key] > 0 for key in timed)
    assert figures["steps"] == 50 and figures["dt"] == 0.002 and figures["nv"] == 87


def test_harvest_tick_is_compliant_and_comes_back():
    # The benchmark's tick is the real loop (readings → wrench processing → controller):
    # a 10 N push moves the tool by f/K_P = 12.5 mm (autonomous mode, Eq. 24), and once the
    # push is gone the spring brings it back.
    sim = VineyardSim(scenario="visible", seed=2)
    tick = harvest_control_tick()
    state = sim.state()
    for _ in range(50):
        state = sim.step(tick(state))
    start = sim.data.site("left_tcp").xpos.copy()
    sim.push("left", np.array([10.0, 0.0, 0.0]))
    for _ in range(1000):
        command = tick(state)
        assert isinstance(command, RobotCommand)
        state = sim.step(command)
    moved = sim.data.site("left_tcp").xpos - start
    assert abs(moved[0] - 0.0125) < 0.0015 and np.abs(moved[1:]).max() < 0.003
    sim.clear_pushes()
    for _ in range(1000):
        state = sim.step(tick(state))
    assert np.abs(sim.data.site("left_tcp").xpos - start).max() < 0.002
    sim.close()

"""The world benchmark measures what it says, with the real control tick in the loop."""

from __future__ import annotations

import math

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
    assert figures["steps"] == 50 and figures["dt"] == 0.002
    for rtf, step in [("mujoco_rtf", "mujoco_step_us"), ("physics_rtf", "world_step_us"),
                      ("control_loop_rtf", "control_loop_step_us")]:
        assert math.isclose(figures[rtf] * figures[step] * 1e-6, figures["dt"], rel_tol=1e-9)


def test_harvest_tick_holds_the_arms():
    # The benchmark's tick is a real controller: holding its pose, the TCPs stay put.
    sim = VineyardSim(scenario="visible", seed=2)
    tick = harvest_control_tick()
    state = sim.state()
    start = sim.data.site("left_tcp").xpos.copy()
    for _ in range(200):
        command = tick(state)
        assert isinstance(command, RobotCommand)
        state = sim.step(command)
    assert float(((sim.data.site("left_tcp").xpos - start) ** 2).sum() ** 0.5) < 5e-3
    sim.close()

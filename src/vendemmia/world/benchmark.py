"""Benchmark of the world: physics real-time factor, with and without a control tick, and
milliseconds per RGB-D frame at 640×480 and 320×240 (``vendemmia bench sim``).

Figures are medians over ``repeats`` runs (a burst of load on a shared machine moves a
median of five runs less than one run). ``physics_rtf`` is the world's ``step`` (MuJoCo
step, grasp/cut logic, sensor readout, state) with a zero command; ``mujoco_rtf`` is bare
``mj_step``; ``control_loop_rtf`` adds the caller's control tick (state → command) to every
step; ``rgbd_ms_*`` are medians over ``repeats × frames`` frames timed one by one, the depth
noise model included (``rgbd_clean_ms_*`` without it); ``rgbd_vineyard_ms_640x480`` and
``rgbd_vineyard_clean_ms_640x480`` the same for the same scene drawn with the vineyard's look
and stereo depth (:meth:`~vendemmia.world.config.WorldConfig.vineyard`).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import mujoco

from vendemmia.world.config import WorldConfig
from vendemmia.world.simulation import VineyardSim
from vendemmia.world.state import RobotCommand, WorldState


def run_sim_benchmark(
    control_tick: Callable[[WorldState], RobotCommand] | None = None,
    *,
    scenario: str = "multi",
    seed: int = 0,
    sim_seconds: float = 2.0,
    repeats: int = 5,
    frames: int = 12,
) -> dict[str, float]:
    """Run the benchmark and return its figures (see module docstring)."""
    sim = VineyardSim(scenario=scenario, seed=seed)
    steps = max(1, round(sim_seconds / sim.dt))
    zero = RobotCommand.zero()
    out: dict[str, float] = {"steps": float(steps), "dt": sim.dt,
                             "bunches": float(len(sim.spec.bunches)),
                             "nv": float(sim.model.nv)}

    def timed(fn: Callable[[], None]) -> float:
        samples = []
        for _ in range(repeats):
            sim.reset(scenario, seed)
            for _ in range(50):  # let the scene settle (bunches fall asleep)
                sim.step(zero)
            t0 = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - t0)
        return statistics.median(samples)

    def mujoco_only() -> None:
        m, d = sim.model, sim.data
        for _ in range(steps):
            mujoco.mj_step(m, d)

    def world_only() -> None:
        for _ in range(steps):
            sim.step(zero)

    wall = timed(mujoco_only)
    out["mujoco_rtf"] = steps * sim.dt / wall
    out["mujoco_step_us"] = wall / steps * 1e6
    wall = timed(world_only)
    out["physics_rtf"] = steps * sim.dt / wall
    out["world_step_us"] = wall / steps * 1e6
    if control_tick is not None:
        def loop() -> None:
            state = sim.state()
            for _ in range(steps):
                state = sim.step(control_tick(state))

        wall = timed(loop)
        out["control_loop_rtf"] = steps * sim.dt / wall
        out["control_loop_step_us"] = wall / steps * 1e6
    else:
        out["control_loop_rtf"] = float("nan")

    for width, height in ((640, 480), (320, 240)):
        for noise, key in ((True, "rgbd_ms"), (False, "rgbd_clean_ms")):
            out[f"{key}_{width}x{height}"] = _frame_ms(sim, width, height, noise,
                                                       repeats * frames)
    sim.close()
    vineyard = VineyardSim(scenario=scenario, seed=seed, config=WorldConfig.vineyard())
    for noise, key in ((True, "rgbd_vineyard_ms"), (False, "rgbd_vineyard_clean_ms")):
        out[f"{key}_640x480"] = _frame_ms(vineyard, 640, 480, noise, repeats * frames)
    vineyard.close()
    return out


def _frame_ms(sim: VineyardSim, width: int, height: int, noise: bool, count: int) -> float:
    """Median ms of ``count`` head-camera frames of ``sim``, each timed on its own (a burst
    of load on the shared machine moves a median less than a mean), after a warm-up frame
    (the rendering context's creation)."""
    sim.render("head_camera", width, height, noise=noise)
    samples = []
    for _ in range(count):
        t0 = time.perf_counter()
        sim.render("head_camera", width, height, noise=noise)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples) * 1e3

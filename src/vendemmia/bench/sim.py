"""``vendemmia bench sim``: the world's real-time factor with the real control tick.

The control tick closed around the simulation is the one a harvest runs: raw wrist readings
→ :class:`~vendemmia.control.wrench.WrenchBank` → :class:`~vendemmia.control.
SharedController` (both arms holding their pose under admittance, the head looking at the
row) → joint-velocity command.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from vendemmia.control import SharedController
from vendemmia.control.wrench import WrenchBank, WrenchProcessor, tool_inertia_from_model
from vendemmia.robot import farming_robot_description, farming_robot_model
from vendemmia.world.benchmark import run_sim_benchmark
from vendemmia.world.state import RobotCommand, WorldState

PHYSICS_RTF_TARGET = 20.0
RGBD_MS_TARGET = 20.0


def harvest_control_tick() -> Callable[[WorldState], RobotCommand]:
    """A closed-loop tick: readings → h → shared controller → command (holds the arms)."""
    model = farming_robot_model()
    description = farming_robot_description()
    controller = SharedController(model, description)
    bank = WrenchBank([
        WrenchProcessor(tool_inertia_from_model(model, arm.ft_site or ""), 0.002)
        for arm in description.arms
    ])
    gaze = np.array([0.85, 0.0, 1.4])
    wrenches = np.empty((len(bank.processors), 6))
    last: dict[str, Any] = {"poses": None}

    def tick(state: WorldState) -> RobotCommand:
        wrist = state.wrist
        if last["poses"] is None:
            controller.reset(state.q)
            for name, processor in zip(controller.arm_names, bank.processors, strict=True):
                reading = wrist[name]
                processor.calibrate_bias(
                    reading.force, reading.torque, reading.sensor_to_world[:3, :3]
                )
            last["poses"] = np.array([p.position for p in controller.tcp_poses(state.q)])
        # Moments are moved to the TCP of the previous tick: one period old (≈ 0.1 mm).
        bank.process_into(wrist.wrenches, wrist.poses, last["poses"], wrenches)
        out = controller.tick(state.q, wrenches=wrenches, gaze_target=gaze)
        if len(out.tcp_pose_array):
            last["poses"] = out.tcp_pose_array
        return RobotCommand(out.qdot)

    return tick


def run_full_sim_benchmark(seconds: float = 4.0) -> dict[str, Any]:
    """World figures (physics, physics + control, rendering) with the real control tick."""
    figures: dict[str, Any] = dict(
        run_sim_benchmark(harvest_control_tick(), sim_seconds=seconds)
    )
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
            f"  world + control tick:   {figures['control_loop_step_us']:7.1f} us/step, "
            f"real-time factor {figures['control_loop_rtf']:.1f}x",
            f"  RGB-D 640x480: {figures['rgbd_ms_640x480']:.1f} ms with depth noise, "
            f"{figures['rgbd_clean_ms_640x480']:.1f} ms clean (target <= "
            f"{figures['rgbd_ms_target']:.0f} ms)",
            f"  RGB-D 320x240: {figures['rgbd_ms_320x240']:.1f} ms with depth noise, "
            f"{figures['rgbd_clean_ms_320x240']:.1f} ms clean",
        ]
    )

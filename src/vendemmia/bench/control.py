"""Benchmark of the full control tick on the farming robot (n = 21).

A realistic closed loop on a perfect kinematic plant (q ← q + Ts q̇): both arms track moving
targets under admittance, the right arm is pushed now and then (and hand-guided for a while),
the head follows a point, and the targets periodically drive joints against their limits.
Every tick is timed whole (kinematics + task assembly + HQP), on the compiled engine, then
the same loop on the reference engine (the cost of readability). The hierarchies of the same
ticks are then solved again by a straightforward cascade through qpsolvers with OSQP and
with quadprog, timed the same way, and their per-level optima compared with this solver's.

Figures are medians and 99th percentiles in microseconds of wall-clock time: the machine is
shared, so compare ratios measured in the same run rather than absolute numbers across runs.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np

from vendemmia.control import ControllerConfig, SharedController
from vendemmia.errors import InputError
from vendemmia.geometry import matrix_to_quat, rotation_exp
from vendemmia.hqp import Level
from vendemmia.robot import farming_robot_description, farming_robot_model
from vendemmia.tasks.rows import VelocityBox
from vendemmia.types import ArmMode, EndEffectorTarget

#: How many ticks of the run are replayed through the qpsolvers cascades (they are slow).
REPLAY_TICKS = 400


def _level_optimum(level: Level, x: np.ndarray) -> float:
    """½‖w‖² of a level at x: equality residuals and inequality violations."""
    equality, inequality = level.slack(x)
    return 0.5 * (equality**2 + inequality**2)


def _scenario_inputs(controller: SharedController, ticks: int, seed: int):
    """Inputs of every tick of the benchmark's closed loop (deterministic for a seed)."""
    rng = np.random.default_rng(seed)
    dt = controller.config.dt
    starts = {name: controller.hold_pose(name) for name in controller.arm_names}
    limit_phase = rng.uniform(0, 2 * np.pi)
    inputs = []
    for k in range(ticks):
        t = k * dt
        targets = {}
        for i, name in enumerate(controller.arm_names):
            start = starts[name]
            assert start is not None
            omega = 1.2 + 0.3 * i
            radius = 0.12
            # Every few seconds the target is pushed far up and out: joints meet limits.
            reach = 0.35 * max(0.0, np.sin(0.4 * t + limit_phase + i)) ** 8
            offset = np.array(
                [reach, radius * np.sin(omega * t), radius * (1 - np.cos(omega * t)) + reach]
            )
            velocity = np.array([0.0, radius * omega * np.cos(omega * t),
                                 radius * omega * np.sin(omega * t)])
            rotation = rotation_exp(np.array([0.0, 0.3 * np.sin(0.5 * t), 0.0]))
            targets[name] = EndEffectorTarget(
                start.position + offset,
                matrix_to_quat(rotation @ start.rotation),
                linear_velocity=velocity,
            )
        wrenches = np.zeros((len(controller.arm_names), 6))
        phase = t % 6.0
        modes = dict.fromkeys(controller.arm_names, ArmMode.AUTONOMOUS)
        if 1.0 < phase < 2.0:
            wrenches[-1, :3] = -np.array([15.0, -5.0, 8.0])  # a push on the right tool
        if 3.0 < phase < 4.5:
            modes[controller.arm_names[-1]] = ArmMode.HAND_GUIDING
            wrenches[-1, :3] = -np.array([0.0, 12.0, 6.0]) + rng.normal(0, 0.5, 3)
        gaze = np.array([1.0, 0.3 * np.sin(0.7 * t), 1.3])
        inputs.append({"targets": targets, "wrenches": wrenches, "modes": modes,
                       "gaze_target": gaze})
    return inputs


def _median_us(times: np.ndarray) -> float | None:
    return float(np.median(times) * 1e6) if times.size else None


def run_control_benchmark(ticks: int = 5000, seed: int = 0) -> dict[str, Any]:
    """Run the closed loop for ``ticks`` ticks and return the figures (see module docstring)."""
    if ticks < 100:
        raise InputError("ticks", f"need at least 100 ticks, got {ticks}")
    model = farming_robot_model()
    description = farming_robot_description()
    controller = SharedController(model, description, ControllerConfig())
    q = controller.kinematics.nominal_posture.copy()
    controller.reset(q)
    inputs = _scenario_inputs(controller, ticks, seed)
    loop = _closed_loop(controller, inputs, replay_every=max(1, ticks // REPLAY_TICKS))
    tick_times, settled_by_check = loop["tick_times"], loop["settled_by_check"]
    problems = loop["problems"]
    figures: dict[str, Any] = {
        "n_dof": controller.n,
        "ticks": ticks,
        "engine": controller.engine_name,
        "levels": len(problems[0][0]) if problems else 0,
        "tick_median_us": float(np.median(tick_times) * 1e6),
        "tick_p99_us": float(np.percentile(tick_times, 99) * 1e6),
        "hqp_median_us": float(np.median(loop["solve_times"]) * 1e6),
        "ticks_settled_by_active_set_check": int(settled_by_check.sum()),
        "tick_median_us_active_set_check": _median_us(tick_times[settled_by_check]),
        "tick_median_us_daqp": _median_us(tick_times[~settled_by_check]),
        "ticks_near_a_limit": loop["near_limit_ticks"],
        "degraded_ticks": loop["degraded"],
        "max_position_limit_violation": max(loop["worst_position"], 0.0),
        "max_velocity_limit_violation": max(loop["worst_velocity"], 0.0),
        "replayed_ticks": len(problems),
    }
    # The same closed loop on the reference engine: what readability costs.
    reference = SharedController(model, description, ControllerConfig(), engine="reference")
    reference.reset(q)
    reference_times = _closed_loop(reference, inputs, replay_every=0)["tick_times"]
    figures["reference_tick_median_us"] = float(np.median(reference_times) * 1e6)
    figures["reference_tick_p99_us"] = float(np.percentile(reference_times, 99) * 1e6)
    figures.update(_replay_against_qpsolvers(controller, problems))
    if figures.get("osqp_cascade_median_us"):
        figures["speedup_vs_osqp"] = figures["osqp_cascade_median_us"] / figures["tick_median_us"]
    if figures.get("quadprog_cascade_median_us"):
        figures["speedup_vs_quadprog"] = (
            figures["quadprog_cascade_median_us"] / figures["tick_median_us"]
        )
    return figures


def _closed_loop(controller: SharedController, inputs: list[dict[str, Any]],
                 replay_every: int) -> dict[str, Any]:
    """Run ``controller`` in the closed loop on ``inputs`` (one entry per tick), timing each
    tick; keep every ``replay_every``-th hierarchy (none for 0) for the replay."""
    ticks = len(inputs)
    q = controller.kinematics.nominal_posture.copy()
    dt = controller.config.dt
    lim = controller.kinematics.limits
    bounded = np.isfinite(lim.position_lower)
    span = (lim.position_upper - lim.position_lower)[bounded]
    tick_times = np.empty(ticks)
    solve_times = np.empty(ticks)
    settled_by_check = np.zeros(ticks, dtype=bool)
    problems: list[tuple[tuple[Level, ...], VelocityBox, np.ndarray]] = []
    near_limit_ticks = degraded = 0
    worst_position = worst_velocity = 0.0
    for k in range(ticks):
        start = time.perf_counter()
        out = controller.tick(q, **inputs[k])
        tick_times[k] = time.perf_counter() - start
        assert out.hqp is not None
        solve_times[k] = sum(r.solve_time_s for r in out.hqp.levels)
        # A tick the active-set check settled ran no QP: no level reports DAQP iterations.
        settled_by_check[k] = all(r.iterations == 0 for r in out.hqp.levels)
        degraded += not out.ok
        if replay_every and k % replay_every == 0 and controller.last_problem is not None:
            levels, box = controller.last_problem
            problems.append((levels, box, out.hqp.x.copy()))
        q = q + dt * out.qdot
        margin = np.minimum(q - lim.position_lower, lim.position_upper - q)[bounded]
        near_limit_ticks += bool((margin < 0.02 * span).any())
        worst_position = max(worst_position, float(-margin.min()))
        worst_velocity = max(
            worst_velocity, float((np.abs(out.qdot) - lim.velocity_upper).max())
        )
    return {"tick_times": tick_times, "solve_times": solve_times,
            "settled_by_check": settled_by_check, "problems": problems,
            "near_limit_ticks": near_limit_ticks, "degraded": degraded,
            "worst_position": worst_position, "worst_velocity": worst_velocity}


def _replay_against_qpsolvers(
    controller: SharedController,
    problems: list[tuple[tuple[Level, ...], VelocityBox, np.ndarray]],
) -> dict[str, Any]:
    """Solve the recorded hierarchies with this solver and the qpsolvers cascades.

    The disagreement of a level is |f_own − f_ref| / max(1, |f_ref|), f = ½‖w‖² the level's
    optimal slack; the figure is the worst over levels and replayed ticks.
    """
    from vendemmia.hqp.qpsolvers_cascade import solve_cascade

    figures: dict[str, Any] = {}
    own_times = []
    for levels, box, _ in problems:
        start = time.perf_counter()
        controller.solver.solve(levels, box.lower, box.upper)
        own_times.append(time.perf_counter() - start)
    figures["daqp_replay_median_us"] = float(np.median(own_times) * 1e6)
    worst_overall = 0.0
    for solver in ("osqp", "quadprog"):
        times = []
        worst = 0.0
        for levels, box, x_own in problems:
            with warnings.catch_warnings():
                # OSQP reports "solved inaccurate" on some levels: that is what is measured.
                warnings.simplefilter("ignore")
                start = time.perf_counter()
                x_ref = solve_cascade(levels, box.lower, box.upper, solver=solver).x
                times.append(time.perf_counter() - start)
            for level in levels:
                own = _level_optimum(level, x_own)
                ref = _level_optimum(level, x_ref)
                worst = max(worst, abs(own - ref) / max(1.0, abs(ref)))
        figures[f"{solver}_cascade_median_us"] = float(np.median(times) * 1e6)
        figures[f"{solver}_cascade_p99_us"] = float(np.percentile(times, 99) * 1e6)
        figures[f"{solver}_max_level_disagreement"] = float(worst)
        if solver == "quadprog":
            worst_overall = worst
    figures["max_level_disagreement"] = worst_overall
    return figures


def _format_us(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f} us"


def format_control_benchmark(figures: dict[str, Any]) -> str:
    """Human-readable summary of :func:`run_control_benchmark`'s figures."""
    lines = [
        f"control tick, farming robot n = {figures['n_dof']}, {figures['levels']} levels, "
        f"{figures['ticks']} closed-loop ticks",
        f"  full tick (kinematics + tasks + HQP): median {figures['tick_median_us']:.1f} us, "
        f"p99 {figures['tick_p99_us']:.1f} us",
        f"  of which the compiled call (assembly, kinematics, active-set check): median "
        f"{figures['hqp_median_us']:.1f} us",
        f"  the same loop on the reference engine (NumPy, task by task): median "
        f"{figures['reference_tick_median_us']:.1f} us, p99 "
        f"{figures['reference_tick_p99_us']:.1f} us "
        f"({figures['reference_tick_median_us'] / figures['tick_median_us']:.1f}x the "
        f"{figures['engine']} tick)",
        f"  ticks settled by the active-set check: "
        f"{figures['ticks_settled_by_active_set_check']} (tick median "
        f"{_format_us(figures['tick_median_us_active_set_check'])}); by the DAQP cascade: "
        f"{figures['ticks'] - figures['ticks_settled_by_active_set_check']} (tick median "
        f"{_format_us(figures['tick_median_us_daqp'])})",
        f"  ticks with a joint within 2% of a limit: {figures['ticks_near_a_limit']}; "
        f"degraded ticks: {figures['degraded_ticks']}",
        f"  worst limit violation: position {figures['max_position_limit_violation']:.2e}, "
        f"velocity {figures['max_velocity_limit_violation']:.2e}",
        f"same hierarchies, {figures['replayed_ticks']} ticks replayed:",
        f"  this solver                  median {figures['daqp_replay_median_us']:.1f} us",
    ]
    for solver in ("osqp", "quadprog"):
        key = f"{solver}_cascade_median_us"
        if key in figures:
            lines.append(
                f"  qpsolvers + {solver:<9}      median {figures[key]:.1f} us, "
                f"p99 {figures[f'{solver}_cascade_p99_us']:.1f} us, "
                f"worst level disagreement {figures[f'{solver}_max_level_disagreement']:.1e}"
            )
    if "speedup_vs_osqp" in figures:
        lines.append(
            f"  full tick is {figures['speedup_vs_osqp']:.1f}x faster than the OSQP cascade, "
            f"{figures['speedup_vs_quadprog']:.1f}x faster than the quadprog cascade"
        )
    return "\n".join(lines)

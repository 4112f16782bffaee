"""What a harvest achieved: the run's summary (``summary.json``).

The mission decides from its sensors; this report judges it against the world's truth (the
bunches in the scene, the world's ``harvested``, ``dropped`` and ``torn`` events, the
simulated operator's effort), which only an evaluation may read. Each attempt is matched to
the true bunch nearest its perceived centre.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from vendemmia.world.state import DROPPED, HARVESTED

if TYPE_CHECKING:
    from vendemmia.mission.harvest import Harvest
    from vendemmia.mission.records import Attempt

TORN = "torn"
MATCH_DISTANCE = 0.12  # m, perceived centre to true centre for an attempt to name a bunch


def _match(attempts: list[Attempt], centers: np.ndarray) -> dict[int, int]:
    """Attempt number → true bunch index (the nearest, within MATCH_DISTANCE)."""
    out = {}
    for a in attempts:
        if len(centers) == 0:
            break
        d = np.linalg.norm(centers - a.centroid, axis=1)
        i = int(np.argmin(d))
        if d[i] < MATCH_DISTANCE:
            out[a.number] = i
    return out


def summarize(harvest: Harvest, scenario: str, seed: int, wall_s: float,
              status: str = "completed", error: str = "") -> dict[str, Any]:
    """The run's summary (see the module docstring); plain JSON-able data."""
    sim = harvest.sim
    truth = sim.ground_truth()
    centers = np.array([b.center for b in truth.bunches]) if truth.bunches else np.zeros((0, 3))
    # The centres at the start: a harvested bunch has moved, the attempt saw it hanging.
    start_centers = np.array([b.center for b in harvest.initial_truth.bunches]) \
        if harvest.initial_truth.bunches else centers
    matched = _match(harvest.attempts, start_centers)
    fate: dict[int, tuple[str, float]] = {}
    for e in sim.events:
        if e.kind in (HARVESTED, DROPPED, TORN) and e.bunch is not None:
            fate.setdefault(e.bunch, (e.kind, e.time))
    harvested = sorted(i for i, (kind, _) in fate.items() if kind == HARVESTED)
    by_bunch = {i: a for a in harvest.attempts if (i := matched.get(a.number)) is not None}
    failed = []
    for i, b in enumerate(truth.bunches):
        if i in harvested:
            continue
        attempt = by_bunch.get(i)
        if i in fate:
            reason = f"{fate[i][0]} at t = {fate[i][1]:.1f} s"
        elif attempt is not None:
            reason = attempt.reason or "attempt not finished"
        else:
            reason = "never attempted (not seen, or the run ended first)"
        failed.append({"bunch": i, "name": b.name, "reason": reason})
    cycle = [round((fate[i][1] if a.ended_at is None else a.ended_at) - a.started_at, 3)
             for i, a in sorted(by_bunch.items()) if i in harvested]
    operator = sim.operator.status
    return {
        "scenario": scenario,
        "seed": seed,
        "world": "vineyard" if sim.config.vineyard_look else "default",
        "detector": harvest.config.harvest.detector,
        "status": status,
        "stop_reason": harvest.stop_reason or error,
        "bunches_total": len(truth.bunches),
        "bunches_harvested": len(harvested),
        "harvested": harvested,
        "bunches_failed": failed,
        "attempts": [_attempt(a, matched.get(a.number)) for a in harvest.attempts],
        "help_requests": sum(a.help_requests for a in harvest.attempts),
        "hand_guiding_s": round(sum(a.hand_guiding_s for a in harvest.attempts), 3),
        "cycle_times_s": cycle,
        "operator_effort_Ns": round(float(operator.effort), 3),
        "operator_peak_force_N": round(float(operator.peak_force), 3),
        "joint_limit_violations": harvest.joint_limit_violations,
        "max_switch_jump_mps": float(harvest.max_switch_jump),
        "faults": harvest.faults.report(harvest.machine.history),
        "transitions": [
            {"time": round(r.time, 3), "from": r.source, "to": r.target, "trigger": r.trigger,
             "reason": r.reason}
            for r in harvest.machine.history
        ],
        "sim_s": round(harvest.time, 3),
        "wall_s": round(wall_s, 3),
        "ticks": harvest.ticks,
    }


def _attempt(a: Attempt, bunch: int | None) -> dict[str, Any]:
    return {
        "number": a.number,
        "bunch": bunch,
        "arm": a.arm,
        "started_at": round(a.started_at, 3),
        "ended_at": None if a.ended_at is None else round(a.ended_at, 3),
        "cut_source": a.cut_source,
        "cut_point": None if a.cut_point is None else [round(float(v), 4) for v in a.cut_point],
        "help_requests": a.help_requests,
        "hand_guiding_s": round(a.hand_guiding_s, 3),
        "cut_attempts": a.cut_attempts,
        "outcome": a.outcome,
        "reason": a.reason,
    }

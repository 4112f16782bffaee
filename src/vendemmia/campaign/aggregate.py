"""A campaign's aggregate: per scenario and variant, from the runs' stored summaries.

Definitions (over the completed runs of a group; failed runs are counted apart):

- success rate: bunches harvested ÷ bunches the runs set out to harvest, where a run sets
  out to harvest ``min(bunches in its scene, harvest.max_bunches)``; with its 95 % Wilson
  score interval (:func:`wilson_interval`).
- safe ends: bunches harvested or ended with a recorded reason that is neither a drop nor a
  tear, ÷ the bunches in the scenes (``absent`` must reach 1: every bunch ends safely).
- cycle time per harvested bunch (median, p90, s); help requests and hand-guiding time per
  bunch attempted; the operator's effort (N·s) and peak force (N) per run that asked for
  help (median, p90, max).
- perception failures by stage: head scans without a confident cut point
  (``peduncle_predicted``), wrist looks without one (``no_cut_point``), runs whose head scan
  found no bunch at all.
- safe stops (other than at the time limit), runs that reached the time limit.
- joint-limit violations (ticks, summed), the largest TCP velocity jump at a mode switch.
- faults: for each kind, the runs it happened in and how often each outcome followed,
  read again from each run's transitions (:func:`vendemmia.mission.faults.outcome`, so
  that stored runs are judged by the current rule).

Wall-clock figures (which depend on the machine and its load) are kept apart, under
``timing``, so that the rest of the aggregate depends only on the runs.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from vendemmia.mission.faults import outcome
from vendemmia.world.scenario import SCENARIO_NAMES

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile
UNSAFE = ("dropped", "torn")


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (default 95 %); (0, 1) with no
    trials."""
    if trials <= 0:
        return 0.0, 1.0
    p = successes / trials
    denominator = 1.0 + z * z / trials
    center = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, center - half), min(1.0, center + half)


def _stats(values: Sequence[float], digits: int = 3) -> dict[str, float | None]:
    """Median, p90 and max of ``values`` (None for each without values)."""
    if not values:
        return {"median": None, "p90": None, "max": None}
    a = np.asarray(values, dtype=float)
    return {"median": round(float(np.median(a)), digits),
            "p90": round(float(np.percentile(a, 90)), digits),
            "max": round(float(a.max()), digits)}


def _aimed(row: dict[str, Any]) -> int:
    """Bunches the run set out to harvest."""
    limit = row["spec"]["config"].get("harvest", {}).get("max_bunches", 10)
    return min(int(row["summary"]["bunches_total"]), int(limit))


def _stopped(summary: dict[str, Any]) -> bool:
    return any(t["trigger"] == "safe_stop" for t in summary["transitions"])


def _triggers(summary: dict[str, Any]) -> Counter:
    return Counter(t["trigger"] for t in summary["transitions"])


def group_figures(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The figures of one scenario × variant (see the module docstring)."""
    done = [r for r in rows if r["status"] == "completed" and r["summary"] is not None]
    summaries = [r["summary"] for r in done]
    aimed = sum(_aimed(r) for r in done)
    harvested = sum(min(s["bunches_harvested"], _aimed(r)) for r, s in zip(done, summaries,
                                                                             strict=True))
    total = sum(s["bunches_total"] for s in summaries)
    safe = sum(s["bunches_harvested"] + sum(
        1 for f in s["bunches_failed"] if not f["reason"].startswith(UNSAFE))
        for s in summaries)
    attempted = sum(len(s["attempts"]) for s in summaries)
    cycles = [c for s in summaries for c in s["cycle_times_s"]]
    helped = [s for s in summaries if s["help_requests"] > 0]
    triggers = Counter()
    for s in summaries:
        triggers += _triggers(s)
    blind = sum(1 for s in summaries if not s["attempts"])
    low, high = wilson_interval(harvested, aimed)
    cycle = _stats(cycles, 2)
    effort = _stats([s["operator_effort_Ns"] for s in helped], 2)
    peak = _stats([s["operator_peak_force_N"] for s in helped], 2)
    return {
        "runs": len(rows),
        "failed_runs": len(rows) - len(done),
        "bunches_aimed": aimed,
        "bunches_harvested": harvested,
        "bunches_in_scenes": total,
        "success_rate": round(harvested / aimed, 4) if aimed else None,
        "success_ci95": [round(low, 4), round(high, 4)],
        "safe_end_rate": round(safe / total, 4) if total else None,
        "cycle_time_median_s": cycle["median"],
        "cycle_time_p90_s": cycle["p90"],
        "help_requests_per_bunch": round(sum(s["help_requests"] for s in summaries)
                                         / attempted, 3) if attempted else None,
        "hand_guiding_s_per_bunch": round(sum(s["hand_guiding_s"] for s in summaries)
                                          / attempted, 2) if attempted else None,
        "operator_effort_Ns_median": effort["median"],
        "operator_effort_Ns_p90": effort["p90"],
        "operator_peak_force_N_median": peak["median"],
        "operator_peak_force_N_max": peak["max"],
        "perception_failures": {"head": triggers["peduncle_predicted"],
                                "wrist": triggers["no_cut_point"],
                                "no_bunch_seen": blind},
        "joint_limit_violations": sum(s["joint_limit_violations"] for s in summaries),
        "max_switch_jump_mps": max((s["max_switch_jump_mps"] for s in summaries), default=0.0),
        "safe_stops": sum(1 for s in summaries if _stopped(s)
                          and not s["stop_reason"].startswith("time limit")),
        "time_limit_runs": sum(1 for s in summaries if s["stop_reason"].startswith("time limit")),
        "faults": fault_outcomes(summaries),
    }


def fault_outcomes(summaries: Iterable[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Fault kind → ``runs`` it happened in and ``outcomes`` (outcome → count)."""
    out: dict[str, dict[str, Any]] = {}
    for s in summaries:
        for fault in s.get("faults", []):
            entry = out.setdefault(fault["kind"], {"runs": 0, "outcomes": {}})
            entry["runs"] += 1
            result, _ = outcome(fault["kind"], fault["first_at"], fault["last_at"],
                                s["transitions"])
            entry["outcomes"][result] = entry["outcomes"].get(result, 0) + 1
    return {k: {"runs": v["runs"], "outcomes": dict(sorted(v["outcomes"].items()))}
            for k, v in sorted(out.items())}


def aggregate(name: str, run_ids: Sequence[str], rows: Sequence[dict[str, Any]]
              ) -> dict[str, Any]:
    """The campaign's aggregate (``campaign.json``) from its stored rows; ``run_ids`` are
    all of its runs (those without a row are ``missing``)."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[row["scenario"], row["variant"]].append(row)
    scenarios: dict[str, dict[str, Any]] = {}
    order = {name: k for k, name in enumerate(SCENARIO_NAMES)}
    for (scenario, variant), members in sorted(groups.items(),
                                               key=lambda g: (order.get(g[0][0], 99), g[0])):
        scenarios.setdefault(scenario, {})[variant] = group_figures(members)
    failures = [{"run_id": r["run_id"], "scenario": r["scenario"], "seed": r["seed"],
                 "variant": r["variant"], "reason": r["reason"]}
                for r in rows if r["status"] != "completed"]
    walls = [r["wall_s"] for r in rows]
    return {
        "name": name,
        "runs": len(run_ids),
        "completed_runs": sum(1 for r in rows if r["status"] == "completed"),
        "failed_runs": len(failures),
        "missing_runs": len(run_ids) - len(rows),
        "joint_limit_violations": sum(g["joint_limit_violations"] for v in scenarios.values()
                                      for g in v.values()),
        "scenarios": scenarios,
        "failures": sorted(failures, key=lambda f: f["run_id"]),
        "timing": {"run_wall_s": _stats(walls, 2),
                   "run_cpu_s": _stats([r["summary"]["worker_cpu_s"] for r in rows
                                        if r["summary"] and "worker_cpu_s" in r["summary"]], 2),
                   "sim_s_total": round(sum(r["summary"]["sim_s"] for r in rows
                                            if r["summary"] is not None), 1)},
    }

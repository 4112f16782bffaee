"""``campaign.png``: success rate per scenario and variant with its 95 % interval, and the
distributions of the cycle time per bunch (s) and of the operator's effort (N·s)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def plot_campaign(report: dict[str, Any], rows: Sequence[dict[str, Any]],
                  path: str | Path) -> Path:
    """Draw the campaign's figure from its aggregate ``report`` and stored ``rows``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(report["scenarios"])
    variants = sorted({v for g in report["scenarios"].values() for v in g},
                      key=lambda v: (v != "nominal", v))
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    _success(axes[0], report, scenarios, variants)
    cycles: list[tuple[str, list[float]]] = []
    efforts: list[tuple[str, list[float]]] = []
    for scenario in scenarios:
        for variant in variants:
            group = [r["summary"] for r in rows if r["scenario"] == scenario
                     and r["variant"] == variant and r["status"] == "completed"]
            label = f"{scenario}\n{variant}"
            cycle = [c for s in group for c in s["cycle_times_s"]]
            effort = [s["operator_effort_Ns"] for s in group if s["help_requests"] > 0]
            if cycle:
                cycles.append((label, cycle))
            if effort:
                efforts.append((label, effort))
    for ax, data, title, unit in ((axes[1], cycles, "cycle time per harvested bunch", "s"),
                                  (axes[2], efforts, "operator effort per run with help",
                                   "N·s")):
        if data:
            ax.boxplot([d for _, d in data], tick_labels=[n for n, _ in data],
                       showfliers=True)
        ax.set_title(title)
        ax.set_ylabel(unit)
        ax.tick_params(axis="x", labelrotation=90, labelsize=7)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"campaign {report['name']}: {report['runs']} runs, "
                 f"{report['failed_runs']} failed")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _success(ax: Any, report: dict[str, Any], scenarios: list[str], variants: list[str]
             ) -> None:
    """Grouped bars: one group per scenario, one bar per variant, Wilson 95 % whiskers."""
    width = 0.8 / max(1, len(variants))
    x = np.arange(len(scenarios))
    for k, variant in enumerate(variants):
        rates, low, high = [], [], []
        for scenario in scenarios:
            g = report["scenarios"][scenario].get(variant)
            rate = np.nan if g is None or g["success_rate"] is None else g["success_rate"]
            lo, hi = (rate, rate) if g is None else g["success_ci95"]
            rates.append(rate)
            low.append(max(0.0, rate - lo) if np.isfinite(rate) else 0.0)
            high.append(max(0.0, hi - rate) if np.isfinite(rate) else 0.0)
        ax.bar(x + (k - (len(variants) - 1) / 2) * width, rates, width, label=variant,
               yerr=[low, high], capsize=3)
    ax.set_xticks(x, scenarios)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("bunches harvested / set out to harvest")
    ax.set_title("success rate (95 % Wilson interval)")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)

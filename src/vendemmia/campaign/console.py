"""What ``vendemmia campaign`` shows: a progress bar (runs done of all, failed, runs per
minute, time left) while it runs, then a table per scenario and variant and a table of the
faults and their outcomes (the style of ``vendemmia harvest``'s tables)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table


@contextmanager
def campaign_progress(console: Console, label: str, total: int, done: int
                      ) -> Iterator[Callable[[dict[str, Any]], None]]:
    """A bar over the campaign's runs (``done`` of ``total`` already in the store); yields
    the callback that takes each new result."""
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("failed {task.fields[failed]}"),
               TextColumn("{task.fields[rate]} runs/min"),
               TextColumn("left {task.fields[left]}"), TimeElapsedColumn())
    start = time.monotonic()
    counts = {"new": 0, "failed": 0}
    with Progress(*columns, console=console, transient=False) as bar:
        task = bar.add_task(label, total=total, completed=done, failed=0, rate="-", left="-")

        def update(result: dict[str, Any]) -> None:
            counts["new"] += 1
            counts["failed"] += result["status"] != "completed"
            minutes = (time.monotonic() - start) / 60.0
            rate = counts["new"] / minutes if minutes > 0 else 0.0
            remaining = total - done - counts["new"]
            left = remaining / rate if rate > 0 else float("nan")
            bar.update(task, advance=1, failed=counts["failed"], rate=f"{rate:.1f}",
                       left="-" if left != left else f"{left:.1f} min")

        yield update


def _f(value: float | None, fmt: str = ".1f") -> str:
    return "-" if value is None else format(value, fmt)


def campaign_table(report: dict[str, Any]) -> Table:
    """A row per scenario and variant."""
    table = Table(title=f"campaign {report['name']}: {report['runs']} runs, "
                        f"{report['failed_runs']} failed, {report['missing_runs']} not run")
    heads = ("scenario", "variant", "runs", "failed", "success (95 % CI)", "safe ends",
             "cycle med/p90 s", "help/bunch", "guiding s/bunch", "effort med N·s",
             "peak max N", "percep. head/wrist/none", "limit viol.", "max jump mm/s",
             "safe stops")
    for name in heads:
        table.add_column(name, justify="left" if name in ("scenario", "variant") else "right")
    for scenario, variants in report["scenarios"].items():
        for variant, g in variants.items():
            rate = g["success_rate"]
            low, high = g["success_ci95"]
            p = g["perception_failures"]
            table.add_row(
                scenario, variant, str(g["runs"]), str(g["failed_runs"]),
                "-" if rate is None else f"{rate:.0%} ({low:.0%}–{high:.0%})",
                "-" if g["safe_end_rate"] is None else f"{g['safe_end_rate']:.0%}",
                f"{_f(g['cycle_time_median_s'])} / {_f(g['cycle_time_p90_s'])}",
                _f(g["help_requests_per_bunch"], ".2f"), _f(g["hand_guiding_s_per_bunch"]),
                _f(g["operator_effort_Ns_median"]), _f(g["operator_peak_force_N_max"]),
                f"{p['head']}/{p['wrist']}/{p['no_bunch_seen']}",
                str(g["joint_limit_violations"]), f"{g['max_switch_jump_mps'] * 1e3:.2f}",
                str(g["safe_stops"]))
    return table


def faults_table(report: dict[str, Any]) -> Table | None:
    """A row per fault kind, scenario and variant: runs it happened in, its outcomes."""
    rows = [(kind, scenario, variant, f)
            for scenario, variants in report["scenarios"].items()
            for variant, g in variants.items() for kind, f in g["faults"].items()]
    if not rows:
        return None
    table = Table(title="faults injected and what the system did")
    for name in ("fault", "scenario", "variant", "runs", "outcomes"):
        table.add_column(name, justify="right" if name == "runs" else "left")
    for kind, scenario, variant, f in sorted(rows, key=lambda r: r[:3]):
        outcomes = ", ".join(f"{k} {n}" for k, n in f["outcomes"].items())
        table.add_row(kind, scenario, variant, str(f["runs"]), outcomes)
    return table


def failures_table(report: dict[str, Any], limit: int = 10) -> Table | None:
    """The failed runs and why (the first ``limit``)."""
    if not report["failures"]:
        return None
    table = Table(title=f"failed runs ({len(report['failures'])})")
    for name in ("run", "scenario", "seed", "variant", "reason"):
        table.add_column(name)
    for f in report["failures"][:limit]:
        table.add_row(f["run_id"], f["scenario"], str(f["seed"]), f["variant"],
                      f["reason"][:120])
    return table

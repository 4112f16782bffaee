"""What ``vendemmia harvest`` shows in the terminal: a progress bar while a run goes (its
simulated time and state), a summary table after it, and for several seeds one table with a
row per run and the success rate."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table


@contextmanager
def progress_bar(console: Console, label: str, sim_limit: float
                 ) -> Iterator[Callable[[float, str], None]]:
    """A bar over simulated time; yields the callback ``(sim_time, state)``."""
    columns = (TextColumn("[bold]{task.description}"), BarColumn(),
               TextColumn("sim {task.completed:6.1f} s"), TextColumn("{task.fields[state]}"),
               TimeElapsedColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task(label, total=sim_limit, state="")

        def update(sim_time: float, state: str) -> None:
            bar.update(task, completed=sim_time, state=state)

        yield update


def _setting(summary: dict[str, Any]) -> str:
    """What a title adds when the run was not in the default world or not with the default
    detector, e.g. ", vineyard world, learned detector"."""
    look, detector = summary.get("world", "default"), summary.get("detector", "classical")
    return (("" if look == "default" else f", {look} world")
            + ("" if detector == "classical" else f", {detector} detector"))


def summary_table(summary: dict[str, Any]) -> Table:
    """One run's summary as a two-column table."""
    table = Table(title=f"harvest: {summary['scenario']}, seed {summary['seed']}"
                        f"{_setting(summary)} "
                        f"({summary['status']})", show_header=False)
    table.add_column("figure", style="bold")
    table.add_column("value")
    cycles = ", ".join(f"{c:.1f}" for c in summary["cycle_times_s"]) or "-"
    rows = [
        ("bunches harvested", f"{summary['bunches_harvested']} of {summary['bunches_total']}"),
        ("cycle time per bunch", f"{cycles} s"),
        ("help requests", str(summary["help_requests"])),
        ("hand-guiding", f"{summary['hand_guiding_s']:.1f} s"),
        ("operator effort / peak", f"{summary['operator_effort_Ns']:.1f} N·s / "
                                   f"{summary['operator_peak_force_N']:.1f} N"),
        ("joint-limit violations", str(summary["joint_limit_violations"])),
        ("max switch jump", f"{summary['max_switch_jump_mps'] * 1e3:.3f} mm/s"),
        ("simulated / wall time", f"{summary['sim_s']:.1f} s / {summary['wall_s']:.1f} s"),
    ]
    for failed in summary["bunches_failed"]:
        rows.append((f"not harvested: {failed['name']}", failed["reason"]))
    if summary.get("stop_reason"):
        rows.append(("stopped", summary["stop_reason"].splitlines()[0]))
    for name, value in rows:
        table.add_row(name, value)
    return table


def seeds_table(summaries: list[dict[str, Any]]) -> Table:
    """A row per run and the totals (bunches harvested over bunches in the scenes)."""
    table = Table(title=f"harvest: {summaries[0]['scenario']}, {len(summaries)} seeds"
                        f"{_setting(summaries[0])}")
    for name in ("seed", "harvested", "help", "hand-guiding s", "cycle s", "limit viol.",
                 "jump mm/s", "sim s", "wall s", "status"):
        table.add_column(name, justify="right")
    for s in summaries:
        table.add_row(str(s["seed"]), f"{s['bunches_harvested']}/{s['bunches_total']}",
                      str(s["help_requests"]), f"{s['hand_guiding_s']:.1f}",
                      ", ".join(f"{c:.1f}" for c in s["cycle_times_s"]) or "-",
                      str(s["joint_limit_violations"]),
                      f"{s['max_switch_jump_mps'] * 1e3:.3f}", f"{s['sim_s']:.1f}",
                      f"{s['wall_s']:.1f}", s["status"])
    done = sum(s["bunches_harvested"] for s in summaries)
    total = sum(s["bunches_total"] for s in summaries)
    rate = done / total if total else 0.0
    table.caption = f"bunches harvested: {done} of {total} ({rate:.1%})"
    return table

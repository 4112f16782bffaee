"""A whole campaign: what ``vendemmia campaign SPEC`` runs.

:func:`run_campaign` expands the spec into runs, skips those the store already has a result
for (a resumed campaign never runs a finished run again; ``retry_failed`` runs the failed
ones again), executes the others (local workers or Ray, :mod:`vendemmia.campaign.execute`),
writes each result to the store as it arrives, and then writes the aggregate of all the
campaign's runs: ``campaign.json`` and ``campaign.png`` in ``out``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vendemmia.campaign.aggregate import aggregate
from vendemmia.campaign.execute import run_local, run_ray
from vendemmia.campaign.spec import CampaignSpec
from vendemmia.campaign.store import RunStore
from vendemmia.campaign.worker import INTERRUPTED

OnResult = Callable[[dict[str, Any]], None]


def run_campaign(spec: CampaignSpec, store_path: str | Path, out: str | Path, *,
                 workers: int = 1, ray_address: str | None = None,
                 retry_failed: bool = False, on_result: OnResult | None = None,
                 on_start: Callable[[int, int], None] | None = None,
                 plot: bool = True) -> dict[str, Any]:
    """Run the campaign ``spec`` (see the module docstring) and return its aggregate.

    Args:
        spec: the validated spec.
        store_path: the SQLite file of results (shared by campaigns).
        out: the folder of ``campaign.json``, ``campaign.png`` and the runs' folders.
        workers: local worker processes, or the CPUs of a ``local`` Ray cluster.
        ray_address: None for local workers; ``"local"`` or a cluster's address for Ray.
        retry_failed: run again the runs whose stored result is a failure.
        on_result: called with each new result, after it is stored (a progress bar).
        on_start: called with (runs in the campaign, runs already finished) before any runs.
        plot: draw ``campaign.png``.
    """
    runs = spec.expand()
    ids = [r.run_id for r in runs]
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    with RunStore(store_path) as store:
        store.begin_campaign(spec.name, spec.model_dump(mode="json"))
        finished = store.finished(ids, include_failed=not retry_failed)
        todo = [r for r in runs if r.run_id not in finished]
        if on_start is not None:
            on_start(len(runs), len(runs) - len(todo))
        started = time.monotonic()

        def record(result: dict[str, Any]) -> None:
            if result["status"] == INTERRUPTED:
                return
            store.record(result, spec.name)
            if on_result is not None:
                on_result(result)

        if todo:
            if ray_address is None:
                run_local(todo, str(out_dir), workers, record)
            else:
                run_ray(todo, str(out_dir), ray_address, record, num_cpus=workers)
        wall = time.monotonic() - started
        rows = store.results(ids)
    report = aggregate(spec.name, ids, rows)
    report["timing"].update({
        "backend": "local" if ray_address is None else f"ray {ray_address}",
        "workers": workers, "runs_executed": len(todo), "wall_s": round(wall, 1),
        "runs_per_minute": round(len(todo) / wall * 60.0, 2) if todo and wall > 0 else None,
    })
    (out_dir / "campaign.json").write_text(json.dumps(report, indent=2) + "\n")
    if plot:
        from vendemmia.campaign.plot import plot_campaign

        plot_campaign(report, rows, out_dir / "campaign.png")
    return report

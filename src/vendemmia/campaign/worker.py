"""One run of a campaign, in whatever process executes it (a local worker, a Ray task).

:func:`execute_run` runs the harvest through :func:`vendemmia.mission.run.run_harvest`, the
code path of ``vendemmia harvest``, and returns a plain result for the store. It never
raises: a harvest that raises is recorded by ``run_harvest`` itself (status ``error``, with
its traceback), anything around it is caught here (the result's ``status`` is then
``failed``), a run interrupted by Ctrl-C comes back ``interrupted`` (not stored: it runs
again when the campaign resumes), and a run that exceeds its time-out is
stopped from the harvest's progress callback (called every 0.5 s of simulated time) with
:class:`RunTimeoutError`, and recorded as failed with that reason.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from pathlib import Path
from typing import Any

from vendemmia.campaign.spec import RunSpec
from vendemmia.campaign.store import COMPLETED, FAILED
from vendemmia.errors import VendemmiaError

INTERRUPTED = "interrupted"  # a run stopped by Ctrl-C: not stored, run again on resume


class RunTimeoutError(VendemmiaError, RuntimeError):
    """A run took longer than its time-out (wall-clock seconds)."""


def worker_name() -> str:
    """``host:pid`` of this process."""
    return f"{socket.gethostname()}:{os.getpid()}"


def execute_run(run: RunSpec, out_dir: str) -> dict[str, Any]:
    """Run ``run`` into ``out_dir/runs/<run_id>/`` and return its result (see
    :class:`~vendemmia.campaign.store.RunStore`)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    started = time.time()
    cpu = time.process_time()
    result: dict[str, Any] = {"run_id": run.run_id, "run": run.as_dict(), "summary": None,
                              "status": FAILED, "reason": "", "traceback": "",
                              "started_at": started, "worker": worker_name()}
    try:
        from vendemmia.mission.config import HarvestConfig
        from vendemmia.mission.run import RunOptions, run_harvest

        deadline = time.monotonic() + run.timeout_s

        def check(sim_time: float, state: str) -> None:
            if time.monotonic() > deadline:
                raise RunTimeoutError(f"timed out after {run.timeout_s:g} s of wall time "
                                 f"(at {sim_time:.1f} s simulated, in {state})")

        folder = Path(out_dir) / "runs" / run.run_id
        summary = run_harvest(run.scenario, run.seed, HarvestConfig.from_mapping(run.config),
                              folder, options=RunOptions(record=run.record, echo=False),
                              progress=check)
        summary["worker_cpu_s"] = round(time.process_time() - cpu, 3)  # this process's
        result["summary"] = summary  # CPU time for the run: the work, whatever the load
        if summary["status"] in (COMPLETED, INTERRUPTED):
            result["status"] = summary["status"]
        else:
            error = summary.get("error") or summary.get("stop_reason") or summary["status"]
            first, _, rest = error.partition("\n")
            result["reason"] = first.removeprefix("RunTimeoutError: ")
            result["traceback"] = rest
    except Exception as exc:  # a worker hands back every failure, as data
        result["reason"] = f"{type(exc).__name__}: {exc}"
        result["traceback"] = traceback.format_exc()
    result["finished_at"] = time.time()
    return result

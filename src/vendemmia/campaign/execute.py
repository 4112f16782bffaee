"""Where a campaign's runs execute: local worker processes, or a Ray cluster.

Both backends take the runs still to do and call ``on_result`` in the driver process, once
per run, with the result :func:`~vendemmia.campaign.worker.execute_run` returned (or a
failed result made here when the run's process died or was cancelled); only the driver
writes the store.

- :func:`run_local`: a :class:`concurrent.futures.ProcessPoolExecutor` of ``workers``
  processes started with ``spawn`` (no state inherited from the driver: MuJoCo's and the
  renderers' contexts are made in each worker). A worker that dies (a crash in native code,
  the OOM killer) breaks the pool: the runs in flight are charged an attempt and given to a
  new pool; a run in flight at :data:`MAX_ATTEMPTS` breakages is recorded as failed.
- :func:`run_ray`: Ray tasks (``num_cpus=1``, ``max_retries`` on a worker's death), as
  many in flight as the cluster has CPUs; results collected with ``ray.wait``; a task
  still running :data:`GRACE_S` after its run's time-out is cancelled (``ray.cancel``, which
  kills its worker) and recorded as failed. ``address="local"`` starts a cluster on this
  machine (``ray.init(num_cpus=...)``), any other address joins an existing one
  (``ray.init(address=...)``, e.g. ``"auto"`` or ``"ray://head:10001"``); the cluster's
  workers must be able to import this package.

Each worker runs one harvest at a time on one CPU: both backends start their workers with
the numerical libraries' thread pools at one thread (:data:`ONE_THREAD`, unless the
environment already sets them): with a pool per library and per worker (OpenBLAS, OpenCV,
OpenMP) two workers on two cores oversubscribed them (`campaigns/speed.toml`, 12 short
runs: 88 s on 1 worker and 55 s on 2 before, 1.60×; 89 s and 49 s after, 1.82×).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from vendemmia.campaign.spec import RunSpec
from vendemmia.campaign.store import FAILED
from vendemmia.campaign.worker import execute_run
from vendemmia.errors import InputError

OnResult = Callable[[dict[str, Any]], None]
Runner = Callable[[RunSpec, str], dict[str, Any]]
MAX_ATTEMPTS = 2  # breakages of the local pool a run may be in flight for
ONE_THREAD = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                     "MKL_NUM_THREADS", "NUMBA_NUM_THREADS",
                                     "OPENCV_FOR_THREADS_NUM")}
GRACE_S = 30.0  # s beyond a run's time-out before its Ray task is cancelled


def failed_result(run: RunSpec, reason: str, started_at: float, traceback: str = "",
                  worker: str = "") -> dict[str, Any]:
    """A failed result for a run that handed nothing back."""
    return {"run_id": run.run_id, "run": run.as_dict(), "summary": None, "status": FAILED,
            "reason": reason, "traceback": traceback, "started_at": started_at,
            "finished_at": time.time(), "worker": worker}


def _worker_environment() -> dict[str, str]:
    """The thread settings the workers get: :data:`ONE_THREAD`, the environment's own
    values first."""
    return {name: os.environ.get(name, value) for name, value in ONE_THREAD.items()}


@contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    """``os.environ`` with ``values`` set inside the block (what processes spawned there
    start with), as it was after it."""
    before = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def run_local(runs: Sequence[RunSpec], out_dir: str, workers: int, on_result: OnResult,
              runner: Runner = execute_run) -> None:
    """Run ``runs`` on ``workers`` local processes (see the module docstring)."""
    if workers < 1:
        raise InputError("workers", f"expected at least 1, got {workers}")
    todo = list(runs)
    attempts = {r.run_id: 0 for r in todo}
    context = multiprocessing.get_context("spawn")
    while todo:
        broken: list[RunSpec] = []
        with _environment(_worker_environment()), ProcessPoolExecutor(
                max_workers=min(workers, len(todo)), mp_context=context) as pool:
            started = time.time()
            futures: dict[Future, RunSpec] = {pool.submit(runner, r, out_dir): r for r in todo}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    run = futures[future]
                    try:
                        on_result(future.result())
                    except BrokenProcessPool:
                        broken.append(run)
        todo = []
        for run in broken:
            attempts[run.run_id] += 1
            if attempts[run.run_id] >= MAX_ATTEMPTS:
                on_result(failed_result(run, f"a worker process died {MAX_ATTEMPTS} times "
                                        "while this run was in flight", started))
            else:
                todo.append(run)


def _connect(address: str, num_cpus: int | None) -> None:
    import ray

    options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                               "logging_level": logging.WARNING,
                               "runtime_env": {"env_vars": _worker_environment()}}
    if address == "local":
        ray.init(num_cpus=num_cpus or os.cpu_count() or 1, **options)
    else:
        ray.init(address=address, **options)


def run_ray(runs: Sequence[RunSpec], out_dir: str, address: str, on_result: OnResult,
            num_cpus: int | None = None, max_retries: int = 2,
            runner: Runner = execute_run) -> None:
    """Run ``runs`` as Ray tasks on the cluster at ``address`` (see the module docstring);
    ``num_cpus`` sizes a ``local`` cluster (default: this machine's CPUs)."""
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        _connect(address, num_cpus)
    try:
        task = ray.remote(num_cpus=1, max_retries=max_retries)(runner)
        capacity = max(1, int(ray.cluster_resources().get("CPU", 1)))
        todo = list(runs)
        inflight: dict[Any, tuple[RunSpec, float, float]] = {}  # ref → run, wall, monotonic
        while todo or inflight:
            while todo and len(inflight) < capacity:
                run = todo.pop(0)
                inflight[task.remote(run, out_dir)] = (run, time.time(), time.monotonic())
            ready, _ = ray.wait(list(inflight), num_returns=1, timeout=1.0)
            for ref in ready:
                run, wall, _ = inflight.pop(ref)
                try:
                    on_result(ray.get(ref))
                except ray.exceptions.RayError as exc:
                    on_result(failed_result(run, f"{type(exc).__name__}: {exc}".split("\n")[0],
                                            wall, traceback=str(exc)))
            now = time.monotonic()
            for ref, (run, wall, since) in list(inflight.items()):
                if now - since > run.timeout_s + GRACE_S:
                    ray.cancel(ref, force=True)
                    del inflight[ref]
                    on_result(failed_result(run, f"timed out after {run.timeout_s:g} s of wall "
                                            "time: task cancelled", wall))
    finally:
        if started_here:
            ray.shutdown()

"""Campaigns of a few short real harvests: the same aggregate with 1 worker, 2 workers and
on a local Ray cluster; a run made to fail (its time-out) is recorded as failed and the
others complete; a driver killed with SIGKILL resumes without running a finished run again
and leaves a sound store."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vendemmia.campaign.campaign import run_campaign
from vendemmia.campaign.spec import spec_from_mapping

SRC = Path(__file__).resolve().parents[1] / "src"
SHORT = {"harvest": {"max_bunches": 1, "max_sim_time": 9.0, "patience": 2.0}}
SPEC = {
    "name": "short",
    "scenarios": ["visible", "absent"],
    "seeds": [0, 1],
    "timeout_s": 300,
    "base": SHORT,
    "variants": {"nominal": {}, "stuck": {"timeout_s": 0.3}},
    "runs": [{"scenario": "visible", "seed": 0, "variant": "nominal"},
             {"scenario": "visible", "seed": 1, "variant": "nominal"},
             {"scenario": "absent", "seed": 0, "variant": "nominal"},
             {"scenario": "visible", "seed": 0, "variant": "stuck"}],
}


def _without_timing(report):
    out = {k: v for k, v in report.items() if k not in ("timing", "failures")}
    out["failed"] = sorted(f["run_id"] for f in report["failures"])
    return out


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory):
    folder = tmp_path_factory.mktemp("one")
    report = run_campaign(spec_from_mapping(SPEC), folder / "store.sqlite", folder, workers=1)
    return folder, report


def test_a_failed_run_is_recorded_and_the_others_complete(one_worker):
    folder, report = one_worker
    assert report["runs"] == 4 and report["completed_runs"] == 3
    assert report["failed_runs"] == 1 and report["missing_runs"] == 0
    [failure] = report["failures"]
    assert failure["variant"] == "stuck" and failure["reason"].startswith("timed out after 0.3 s")
    db = sqlite3.connect(folder / "store.sqlite")
    traceback = db.execute("SELECT traceback FROM runs WHERE status = 'failed'").fetchone()[0]
    assert "RunTimeoutError" in traceback
    visible = report["scenarios"]["visible"]["nominal"]
    assert visible["runs"] == 2 and visible["failed_runs"] == 0
    assert visible["joint_limit_violations"] == 0
    assert report["scenarios"]["absent"]["nominal"]["help_requests_per_bunch"] >= 1.0
    assert (folder / "campaign.json").exists() and (folder / "campaign.png").stat().st_size > 0


def test_two_workers_give_the_same_aggregate(one_worker, tmp_path):
    _, report = one_worker
    two = run_campaign(spec_from_mapping(SPEC), tmp_path / "store.sqlite", tmp_path,
                       workers=2, plot=False)
    assert _without_timing(two) == _without_timing(report)


def test_a_local_ray_cluster_gives_the_same_aggregate(one_worker, tmp_path):
    _, report = one_worker
    ray = run_campaign(spec_from_mapping(SPEC), tmp_path / "store.sqlite", tmp_path,
                       workers=2, ray_address="local", plot=False)
    assert ray["timing"]["backend"] == "ray local"
    assert _without_timing(ray) == _without_timing(report)


def test_a_finished_campaign_runs_nothing_again(one_worker):
    folder, report = one_worker
    again = run_campaign(spec_from_mapping(SPEC), folder / "store.sqlite", folder, workers=1,
                         plot=False)
    assert again["timing"]["runs_executed"] == 0
    assert _without_timing(again) == _without_timing(report)


KILL_SPEC = """
name = "killed"
scenarios = ["visible"]
seeds = "0-3"
timeout_s = 300
[base.harvest]
max_bunches = 1
max_sim_time = 6.0
[variants.nominal]
"""


def _driver(spec: Path, folder: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(SRC), "MUJOCO_GL": "egl"}
    return subprocess.Popen(
        [sys.executable, "-m", "vendemmia.cli", "campaign", str(spec), "--workers", "1",
         "--store", str(folder / "store.sqlite"), "--out", str(folder)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)


def _rows(path: Path) -> dict[str, float]:
    db = sqlite3.connect(path)
    try:
        return dict(db.execute("SELECT run_id, started_at FROM runs"))
    except sqlite3.OperationalError:  # not created yet
        return {}
    finally:
        db.close()


def test_a_killed_campaign_resumes_without_redoing_finished_runs(tmp_path):
    spec = tmp_path / "killed.toml"
    spec.write_text(KILL_SPEC)
    store = tmp_path / "store.sqlite"
    driver = _driver(spec, tmp_path)
    try:
        deadline = time.monotonic() + 120
        while not _rows(store) and time.monotonic() < deadline and driver.poll() is None:
            time.sleep(0.05)
        os.kill(driver.pid, signal.SIGKILL)  # the driver, in the middle of the campaign
        driver.wait(10)
    finally:
        try:
            os.killpg(driver.pid, signal.SIGKILL)  # its worker, orphaned
        except ProcessLookupError:
            pass
    before = _rows(store)
    assert 1 <= len(before) < 4
    db = sqlite3.connect(store)
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    db.close()
    resumed = _driver(spec, tmp_path)
    assert resumed.wait(180) == 0
    after = _rows(store)
    assert len(after) == 4
    assert {k: after[k] for k in before} == before  # finished runs were not run again
    db = sqlite3.connect(store)
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    counts = db.execute("SELECT run_id, COUNT(*) FROM attempts GROUP BY run_id").fetchall()
    assert sorted(n for _, n in counts) == [1, 1, 1, 1]

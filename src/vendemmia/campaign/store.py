"""The campaign's results in an embedded SQLite database.

Why SQLite (the standard library's ``sqlite3``): a campaign writes one small row per
finished run, a few per second at most, from one driver process, and reads them back by run
id; what it needs is that a row is written whole or not at all, survives the driver being
killed, and that two campaigns on the same file do not corrupt it. SQLite gives exactly that
with transactions and its write-ahead log (WAL: readers never block the writer, a killed
writer leaves the last committed transaction intact), with no server and no extra
dependency. A columnar store (DuckDB/Parquet) would pay off for analytics over millions of
rows; here the aggregate reads a few thousand rows into Python, and DuckDB's single-writer
lock would make two concurrent campaigns on one file fail rather than wait.

Schema (``SCHEMA``):

- ``runs``: one row per run id, the latest result: scenario, seed, variant, the run's spec
  (JSON), ``status`` (``completed`` or ``failed``), the failure's ``reason`` and
  ``traceback``, the run's summary (JSON, as ``summary.json``), the campaign that ran it,
  when it started and finished (Unix s), its wall time (s), the worker (host:pid) and how
  many times it was executed (``attempts``). A failed result never replaces a completed one.
- ``attempts``: one row per execution that reached the store (the same columns, minus the
  summary): the history, e.g. to check that a resumed campaign ran nothing twice.
- ``campaigns``: a campaign's name, spec (JSON) and when it was first and last started.

Every write is one ``BEGIN IMMEDIATE`` … ``COMMIT`` transaction; a writer that finds the
database locked waits up to ``busy_timeout`` (60 s) instead of failing.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id      TEXT PRIMARY KEY,
    scenario    TEXT NOT NULL,
    seed        INTEGER NOT NULL,
    variant     TEXT NOT NULL,
    spec        TEXT NOT NULL,
    status      TEXT NOT NULL CHECK (status IN ('completed', 'failed')),
    reason      TEXT NOT NULL DEFAULT '',
    traceback   TEXT NOT NULL DEFAULT '',
    summary     TEXT,
    campaign    TEXT NOT NULL,
    started_at  REAL NOT NULL,
    finished_at REAL NOT NULL,
    wall_s      REAL NOT NULL,
    worker      TEXT NOT NULL DEFAULT '',
    attempts    INTEGER NOT NULL DEFAULT 1
);
CREATE TABLE IF NOT EXISTS attempts (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id      TEXT NOT NULL,
    campaign    TEXT NOT NULL,
    status      TEXT NOT NULL,
    reason      TEXT NOT NULL DEFAULT '',
    started_at  REAL NOT NULL,
    finished_at REAL NOT NULL,
    worker      TEXT NOT NULL DEFAULT ''
);
CREATE INDEX IF NOT EXISTS attempts_run ON attempts (run_id);
CREATE TABLE IF NOT EXISTS campaigns (
    name        TEXT PRIMARY KEY,
    spec        TEXT NOT NULL,
    created_at  REAL NOT NULL,
    updated_at  REAL NOT NULL
);
"""

BUSY_TIMEOUT_MS = 60_000
COMPLETED = "completed"
FAILED = "failed"


class RunStore:
    """The results of campaigns in the SQLite file ``path`` (created with its folders).

    A result handed to :meth:`record` is a mapping with ``run_id``, ``status``,
    ``reason``, ``traceback``, ``summary`` (dict or None), ``started_at``, ``finished_at``
    (Unix s), ``worker``, and the run's spec under ``run`` (as ``RunSpec.as_dict``).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_MS / 1000,
                                   isolation_level=None, check_same_thread=False)
        self._db.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
        self._db.execute("PRAGMA journal_mode = WAL")
        self._db.execute("PRAGMA synchronous = FULL")
        with self._transaction():
            for statement in SCHEMA.split(";"):
                if statement.strip():
                    self._db.execute(statement)

    def _transaction(self) -> _Transaction:
        return _Transaction(self._db)

    def close(self) -> None:
        """Close the connection (checkpointing the log)."""
        self._db.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ writes

    def begin_campaign(self, name: str, spec: dict[str, Any]) -> None:
        """Note that campaign ``name`` (with ``spec``) starts or resumes."""
        now = time.time()
        with self._transaction():
            self._db.execute(
                "INSERT INTO campaigns (name, spec, created_at, updated_at) VALUES (?, ?, ?, ?)"
                " ON CONFLICT(name) DO UPDATE SET spec = excluded.spec,"
                " updated_at = excluded.updated_at",
                (name, json.dumps(spec, sort_keys=True), now, now))

    def record(self, result: dict[str, Any], campaign: str) -> None:
        """Write one finished run (and its attempt) in one transaction."""
        run = result["run"]
        summary = result.get("summary")
        row = (result["run_id"], run["scenario"], int(run["seed"]), run["variant"],
               json.dumps(run, sort_keys=True), result["status"], result.get("reason", ""),
               result.get("traceback", ""), None if summary is None else json.dumps(summary),
               campaign, float(result["started_at"]), float(result["finished_at"]),
               float(result["finished_at"]) - float(result["started_at"]),
               result.get("worker", ""))
        with self._transaction():
            self._db.execute(
                "INSERT INTO attempts (run_id, campaign, status, reason, started_at,"
                " finished_at, worker) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (row[0], campaign, row[5], row[6], row[10], row[11], row[13]))
            self._db.execute(
                "INSERT INTO runs (run_id, scenario, seed, variant, spec, status, reason,"
                " traceback, summary, campaign, started_at, finished_at, wall_s, worker)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"
                " ON CONFLICT(run_id) DO UPDATE SET status = excluded.status,"
                " reason = excluded.reason, traceback = excluded.traceback,"
                " summary = excluded.summary, campaign = excluded.campaign,"
                " started_at = excluded.started_at, finished_at = excluded.finished_at,"
                " wall_s = excluded.wall_s, worker = excluded.worker,"
                " attempts = runs.attempts + 1"
                " WHERE runs.status != 'completed' OR excluded.status = 'completed'",
                row)

    # ------------------------------------------------------------------ reads

    def finished(self, run_ids: Iterable[str], include_failed: bool = True) -> set[str]:
        """The ids among ``run_ids`` that have a result (completed, or failed too)."""
        ids = list(run_ids)
        statuses = (COMPLETED, FAILED) if include_failed else (COMPLETED,)
        out: set[str] = set()
        for k in range(0, len(ids), 500):
            chunk = ids[k:k + 500]
            marks = ",".join("?" * len(chunk))
            states = ",".join("?" * len(statuses))
            rows = self._db.execute(
                f"SELECT run_id FROM runs WHERE run_id IN ({marks}) AND status IN ({states})",
                (*chunk, *statuses))
            out.update(r[0] for r in rows)
        return out

    def results(self, run_ids: Iterable[str]) -> list[dict[str, Any]]:
        """The stored rows of ``run_ids`` (those that have one), as dicts with the summary
        decoded."""
        ids = list(run_ids)
        out = []
        for k in range(0, len(ids), 500):
            chunk = ids[k:k + 500]
            marks = ",".join("?" * len(chunk))
            cursor = self._db.execute(f"SELECT * FROM runs WHERE run_id IN ({marks})", chunk)
            names = [d[0] for d in cursor.description]
            for values in cursor:
                row = dict(zip(names, values, strict=True))
                row["spec"] = json.loads(row["spec"])
                row["summary"] = None if row["summary"] is None else json.loads(row["summary"])
                out.append(row)
        order = {r: k for k, r in enumerate(ids)}
        return sorted(out, key=lambda r: order[r["run_id"]])

    def attempts(self, run_id: str | None = None) -> list[dict[str, Any]]:
        """The execution history (of one run, or of all)."""
        query = "SELECT * FROM attempts" + ("" if run_id is None else " WHERE run_id = ?")
        cursor = self._db.execute(query + " ORDER BY id", () if run_id is None else (run_id,))
        names = [d[0] for d in cursor.description]
        return [dict(zip(names, v, strict=True)) for v in cursor]

    def integrity(self) -> str:
        """SQLite's ``PRAGMA integrity_check``: ``"ok"`` for a sound file."""
        return str(self._db.execute("PRAGMA integrity_check").fetchone()[0])


class _Transaction:
    """``BEGIN IMMEDIATE`` … ``COMMIT`` (``ROLLBACK`` on an exception)."""

    def __init__(self, db: sqlite3.Connection) -> None:
        self._db = db

    def __enter__(self) -> None:
        self._db.execute("BEGIN IMMEDIATE")

    def __exit__(self, kind: object, *exc: object) -> None:
        self._db.execute("ROLLBACK" if kind is not None else "COMMIT")

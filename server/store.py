"""The server's durable state: an SQLite file (videos and jobs) and results JSON files.

SQLite runs in WAL mode; every change is one transaction. Results documents are written
atomically (temp file in the same folder, fsync, os.replace), so a reader or a restarted
server sees either the old file or the new one, never half of one.

Jobs that were `queued` or `running` when the server last stopped are marked `failed` at
start-up with `INTERRUPTED_ERROR` (`recover_interrupted`); they are not re-queued, because
a retune posted to the lost run cannot be replayed and a silent rerun would surprise.
"""

from __future__ import annotations

import contextlib
import json
import os
import sqlite3
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal, get_args

# A job's status, the one type for it (the job model, the REST models and this store).
JobStatus = Literal["queued", "running", "done", "failed", "cancelled"]
INTERRUPTED_ERROR = "interrupted: the server stopped while this job was running"
ACTIVE_STATUSES: tuple[JobStatus, ...] = ("queued", "running")
FINAL_STATUSES: tuple[JobStatus, ...] = ("done", "failed", "cancelled")
assert set(ACTIVE_STATUSES + FINAL_STATUSES) == set(get_args(JobStatus))

_SCHEMA = """
CREATE TABLE IF NOT EXISTS videos (
    video_id    TEXT PRIMARY KEY,
    name        TEXT NOT NULL,
    filename    TEXT NOT NULL,
    frames      INTEGER NOT NULL,
    width       INTEGER NOT NULL,
    height      INTEGER NOT NULL,
    fps         REAL NOT NULL,
    size_bytes  INTEGER NOT NULL,
    created_at  TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS jobs (
    job_id           TEXT PRIMARY KEY,
    video_id         TEXT NOT NULL,
    video_name       TEXT NOT NULL,
    sample           TEXT,
    status           TEXT NOT NULL,
    preset           TEXT NOT NULL,
    params           TEXT NOT NULL,
    init             TEXT,
    pace_fps         REAL NOT NULL DEFAULT 0,
    loop             INTEGER NOT NULL DEFAULT 0,
    frames_done      INTEGER NOT NULL DEFAULT 0,
    frames_total     INTEGER NOT NULL DEFAULT 0,
    fps              REAL NOT NULL DEFAULT 0,
    passes           INTEGER NOT NULL DEFAULT 0,
    error            TEXT,
    created_at       TEXT NOT NULL,
    started_at       TEXT,
    finished_at      TEXT,
    results_file     TEXT,
    results_complete INTEGER,
    detections_file  TEXT,
    detections_name  TEXT,
    start_frame      INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_created ON jobs (created_at);
"""
# Columns added after the first release: a database written before them gets them at open.
_ADDED_JOB_COLUMNS = {
    "detections_file": "TEXT",
    "detections_name": "TEXT",
    "start_frame": "INTEGER NOT NULL DEFAULT 0",
}


def utc_now() -> str:
    """ISO 8601 UTC timestamp with milliseconds, e.g. 2026-12-13T15:40:00.123Z."""
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


@dataclass(frozen=True)
class VideoRecord:
    video_id: str
    name: str
    filename: str
    frames: int
    width: int
    height: int
    fps: float
    size_bytes: int
    created_at: str


@dataclass(frozen=True)
class JobRecord:
    job_id: str
    video_id: str
    video_name: str
    sample: str | None
    status: JobStatus
    preset: str
    params: dict[str, Any]
    init: list[float] | None
    pace_fps: float
    loop: bool
    frames_done: int
    frames_total: int
    fps: float
    passes: int
    error: str | None
    created_at: str
    started_at: str | None
    finished_at: str | None
    results_file: str | None
    results_complete: bool | None
    # The job's MOTChallenge detection file in the detections folder, and its uploaded name.
    detections_file: str | None = None
    detections_name: str | None = None
    start_frame: int = 0  # the clip's frame tracking starts from (0-based)


def write_json_atomic(path: Path, doc: Any) -> None:
    """Write `doc` as JSON to `path` so that readers never see a partial file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            json.dump(doc, handle, separators=(",", ":"))
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


class Store:
    """SQLite-backed records of uploaded videos and jobs, safe to use from any thread."""

    def __init__(self, db_path: Path, results_dir: Path) -> None:
        self.db_path = Path(db_path)
        self.results_dir = Path(results_dir)
        self.db_path.parent.mkdir(parents=True, exist_ok=True)
        self.results_dir.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self._conn = sqlite3.connect(self.db_path, check_same_thread=False, isolation_level=None)
        self._conn.row_factory = sqlite3.Row
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=NORMAL")
        self._conn.execute("PRAGMA busy_timeout=5000")
        with self._transaction() as conn:
            for statement in _SCHEMA.split(";"):
                if statement.strip():
                    conn.execute(statement)
            present = {row["name"] for row in conn.execute("PRAGMA table_info(jobs)").fetchall()}
            for column, kind in _ADDED_JOB_COLUMNS.items():
                if column not in present:
                    conn.execute(f"ALTER TABLE jobs ADD COLUMN {column} {kind}")

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._conn.execute("BEGIN IMMEDIATE")
            try:
                yield self._conn
            except BaseException:
                self._conn.execute("ROLLBACK")
                raise
            self._conn.execute("COMMIT")

    def _query(self, sql: str, args: tuple[Any, ...] = ()) -> list[sqlite3.Row]:
        with self._lock:
            return self._conn.execute(sql, args).fetchall()

    # Videos ---------------------------------------------------------------------------

    def add_video(self, record: VideoRecord) -> None:
        with self._transaction() as conn:
            conn.execute(
                "INSERT INTO videos VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    record.video_id,
                    record.name,
                    record.filename,
                    record.frames,
                    record.width,
                    record.height,
                    record.fps,
                    record.size_bytes,
                    record.created_at,
                ),
            )

    def get_video(self, video_id: str) -> VideoRecord | None:
        rows = self._query("SELECT * FROM videos WHERE video_id = ?", (video_id,))
        return VideoRecord(**dict(rows[0])) if rows else None

    def delete_video(self, video_id: str) -> bool:
        with self._transaction() as conn:
            return conn.execute("DELETE FROM videos WHERE video_id = ?", (video_id,)).rowcount == 1

    def list_videos(self) -> list[VideoRecord]:
        rows = self._query("SELECT * FROM videos ORDER BY created_at, rowid")
        return [VideoRecord(**dict(row)) for row in rows]

    # Jobs -----------------------------------------------------------------------------

    def add_job(self, record: JobRecord) -> None:
        values = _job_to_row(record)
        with self._transaction() as conn:
            conn.execute(
                f"INSERT INTO jobs ({', '.join(values)}) VALUES ({', '.join('?' * len(values))})",
                tuple(values.values()),
            )

    def get_job(self, job_id: str) -> JobRecord | None:
        rows = self._query("SELECT * FROM jobs WHERE job_id = ?", (job_id,))
        return _row_to_job(rows[0]) if rows else None

    def list_jobs(self, status: str | None = None) -> list[JobRecord]:
        if status is None:
            rows = self._query("SELECT * FROM jobs ORDER BY created_at DESC, rowid DESC")
        else:
            rows = self._query(
                "SELECT * FROM jobs WHERE status = ? ORDER BY created_at DESC, rowid DESC",
                (status,),
            )
        return [_row_to_job(row) for row in rows]

    def update_job(
        self, job_id: str, *, only_if_status: tuple[str, ...] | None = None, **changes: Any
    ) -> bool:
        """Apply `changes` to one job in one transaction; False if it is missing or in
        another status than `only_if_status`."""
        row = _job_changes_to_row(changes)
        sql = f"UPDATE jobs SET {', '.join(f'{k} = ?' for k in row)} WHERE job_id = ?"
        args: tuple[Any, ...] = (*row.values(), job_id)
        if only_if_status:
            sql += f" AND status IN ({', '.join('?' * len(only_if_status))})"
            args += only_if_status
        with self._transaction() as conn:
            return conn.execute(sql, args).rowcount == 1

    def recover_interrupted(self) -> list[str]:
        """Mark jobs left `queued`/`running` by a stopped server as failed; their ids."""
        with self._transaction() as conn:
            ids = [
                row["job_id"]
                for row in conn.execute(
                    "SELECT job_id FROM jobs WHERE status IN ('queued', 'running')"
                ).fetchall()
            ]
            conn.execute(
                "UPDATE jobs SET status = 'failed', error = ?, finished_at = ? "
                "WHERE status IN ('queued', 'running')",
                (INTERRUPTED_ERROR, utc_now()),
            )
        return ids

    def remove_stale_temp_files(self) -> list[str]:
        """Delete results temp files left by a process killed mid-write (start-up only:
        a live writer's temp file looks the same); their names."""
        removed = []
        for path in self.results_dir.glob(".*.tmp"):
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
                removed.append(path.name)
        return removed

    # Results --------------------------------------------------------------------------

    def results_path(self, job_id: str) -> Path:
        return self.results_dir / f"{job_id}.json"

    def save_results(self, job_id: str, doc: dict[str, Any]) -> None:
        """Write a job's results document atomically and record it."""
        path = self.results_path(job_id)
        write_json_atomic(path, doc)
        self.update_job(
            job_id, results_file=path.name, results_complete=bool(doc.get("complete", True))
        )

    def load_results(self, job_id: str) -> dict[str, Any] | None:
        job = self.get_job(job_id)
        if job is None or not job.results_file:
            return None
        path = self.results_dir / Path(job.results_file).name
        try:
            with open(path, encoding="utf-8") as handle:
                return json.load(handle)
        except FileNotFoundError:
            return None


_JSON_COLUMNS = ("params", "init")
_BOOL_COLUMNS = ("loop", "results_complete")


def _job_changes_to_row(changes: dict[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for key, value in changes.items():
        if key not in JobRecord.__dataclass_fields__ or key == "job_id":
            raise KeyError(f"not a job column: {key}")
        if key in _JSON_COLUMNS and value is not None:
            value = json.dumps(value)
        elif key in _BOOL_COLUMNS and value is not None:
            value = int(bool(value))
        row[key] = value
    return row


def _job_to_row(record: JobRecord) -> dict[str, Any]:
    values = {name: getattr(record, name) for name in JobRecord.__dataclass_fields__}
    job_id = values.pop("job_id")
    return {"job_id": job_id, **_job_changes_to_row(values)}


def _row_to_job(row: sqlite3.Row) -> JobRecord:
    values = dict(row)
    for key in _JSON_COLUMNS:
        if values[key] is not None:
            values[key] = json.loads(values[key])
    for key in _BOOL_COLUMNS:
        if values[key] is not None:
            values[key] = bool(values[key])
    return JobRecord(**values)

"""The server's store: atomic results files and job records that survive a reopen."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.store import INTERRUPTED_ERROR, JobRecord, Store, write_json_atomic


def job(job_id: str, status: str, created_at: str) -> JobRecord:
    return JobRecord(
        job_id=job_id,
        video_id="sample:x",
        video_name="x",
        sample="x",
        status=status,
        preset="default",
        params={"particles": 20},
        init=[1.0, 2.0, 3.0, 4.0],
        pace_fps=0.0,
        loop=False,
        frames_done=0,
        frames_total=10,
        fps=0.0,
        passes=0,
        error=None,
        created_at=created_at,
        started_at=None,
        finished_at=None,
        results_file=None,
        results_complete=None,
    )


def test_atomic_write_replaces_and_leaves_no_temp_files(tmp_path: Path) -> None:
    target = tmp_path / "r.json"
    write_json_atomic(target, {"a": 1})
    write_json_atomic(target, {"a": 2})
    assert json.loads(target.read_text()) == {"a": 2}
    with pytest.raises(TypeError):
        write_json_atomic(target, {"a": object()})  # fails half-way through serialising
    assert json.loads(target.read_text()) == {"a": 2}  # the old document is intact
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_jobs_survive_reopen_and_interrupted_ones_fail(tmp_path: Path) -> None:
    store = Store(tmp_path / "db.sqlite3", tmp_path / "results")
    store.add_job(job("a", "done", "2026-01-01T00:00:00.000Z"))
    store.add_job(job("b", "running", "2026-01-01T00:00:01.000Z"))
    store.add_job(job("c", "queued", "2026-01-01T00:00:01.000Z"))
    store.save_results("a", {"frames": [], "complete": True})
    assert store.update_job("a", only_if_status=("running",), error="x") is False
    store.close()

    store = Store(tmp_path / "db.sqlite3", tmp_path / "results")
    assert sorted(store.recover_interrupted()) == ["b", "c"]
    jobs = store.list_jobs()
    assert [j.job_id for j in jobs] == ["c", "b", "a"]  # newest first, ties by insertion
    by_id = {j.job_id: j for j in jobs}
    assert by_id["a"].status == "done" and by_id["a"].error is None
    assert by_id["a"].init == [1.0, 2.0, 3.0, 4.0] and by_id["a"].params == {"particles": 20}
    assert by_id["a"].results_complete is True
    assert store.load_results("a") == {"frames": [], "complete": True}
    assert all(by_id[k].status == "failed" and by_id[k].error == INTERRUPTED_ERROR for k in "bc")
    assert store.load_results("b") is None
    store.close()


def test_a_database_from_before_detections_gains_their_columns(tmp_path: Path) -> None:
    import dataclasses
    import sqlite3

    from server import store as store_module

    old_schema = store_module._SCHEMA.replace(
        ",\n    detections_file  TEXT,\n    detections_name  TEXT", ""
    )
    assert "detections" not in old_schema
    conn = sqlite3.connect(tmp_path / "db.sqlite3")
    conn.executescript(old_schema)
    row = {
        k: v
        for k, v in store_module._job_to_row(job("old", "done", "2026-01-01T00:00:00.000Z")).items()
        if not k.startswith("detections")
    }
    conn.execute(
        f"INSERT INTO jobs ({', '.join(row)}) VALUES ({', '.join('?' * len(row))})",
        tuple(row.values()),
    )
    conn.commit()
    conn.close()

    store = Store(tmp_path / "db.sqlite3", tmp_path / "results")
    assert store.get_job("old") is not None and store.get_job("old").detections_file is None
    store.add_job(
        dataclasses.replace(
            job("new", "queued", "2026-01-02T00:00:00.000Z"),
            detections_file="new.det.txt",
            detections_name="det.txt",
        )
    )
    assert store.get_job("new").detections_name == "det.txt"
    store.close()

"""Compute slots and the live-job cap, through the REST API of an in-process app: a paused
job and a paced one waiting for its next frame hold no slot (queued work runs past them on
one worker); the cap on live jobs answers 429 naming its limit, and the jobs already queued
all still run."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from support import assert_error, make_settings, wait_job, wait_until

from core.synth import render_scene, tiny_scene, write_video
from server.app import create_app

FRAMES = 40


@pytest.fixture(scope="module")
def samples_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("samples")
    (root / "mover").mkdir()
    write_video(
        root / "mover" / "video.mp4", render_scene(tiny_scene(frames=FRAMES), seed=3).frames, 25.0
    )
    return root


@pytest.fixture
def one_slot(tmp_path: Path, samples_dir: Path) -> Iterator[TestClient]:
    settings = make_settings(tmp_path, samples_dir, workers=1, max_live_jobs=3)
    with TestClient(create_app(settings)) as client:
        yield client


def status(client: TestClient, job_id: str) -> dict:
    return client.get(f"/api/jobs/{job_id}").json()


def test_a_paused_job_gives_its_slot_to_queued_work(one_slot: TestClient) -> None:
    client = one_slot
    held = client.post("/api/jobs", json={"sample": "mover", "pace_fps": 20}).json()["job_id"]
    wait_until(lambda: status(client, held)["frames_done"] >= 2, "the first job tracking", 20)
    assert client.post(f"/api/jobs/{held}/pause").json()["paused"] is True
    queued = client.post("/api/jobs", json={"sample": "mover"}).json()["job_id"]
    done = wait_job(client, queued, 30.0)
    assert done["status"] == "done" and done["frames_done"] == FRAMES
    paused = status(client, held)
    assert paused["status"] == "running" and paused["paused"] is True
    assert paused["frames_done"] < FRAMES  # it did not move while the other one ran
    client.post(f"/api/jobs/{held}/resume")
    client.put(f"/api/jobs/{held}/pace", json={"pace_fps": 0})
    assert wait_job(client, held, 30.0)["status"] == "done"


def test_a_paced_job_waiting_for_its_next_frame_holds_no_slot(one_slot: TestClient) -> None:
    """Two jobs at 2 fps on one worker both run (before, the second queued for 20 s), and
    an unpaced job queued behind them finishes while they are still tracking."""
    client = one_slot
    slow = [
        client.post("/api/jobs", json={"sample": "mover", "pace_fps": 2}).json()["job_id"]
        for _ in range(2)
    ]
    fast = client.post("/api/jobs", json={"sample": "mover"}).json()["job_id"]
    wait_until(
        lambda: all(status(client, j)["frames_done"] >= 2 for j in slow), "both paced jobs", 20
    )
    done = wait_job(client, fast, 30.0)
    assert done["status"] == "done" and done["frames_done"] == FRAMES
    for job_id in slow:
        job = status(client, job_id)
        assert job["status"] == "running" and job["frames_done"] < FRAMES / 2, job
        client.delete(f"/api/jobs/{job_id}")


def test_the_live_job_cap_answers_429_and_loses_nothing_queued(one_slot: TestClient) -> None:
    client = one_slot
    blocker = client.post("/api/jobs", json={"sample": "mover", "pace_fps": 10}).json()["job_id"]
    queued = [client.post("/api/jobs", json={"sample": "mover"}).json()["job_id"] for _ in range(2)]
    refused = client.post("/api/jobs", json={"sample": "mover"})
    assert_error(refused, 429, "--max-jobs", "3")
    assert len(client.get("/api/jobs").json()) == 3  # the refused one was not stored
    client.delete(f"/api/jobs/{blocker}")
    for job_id in queued:
        assert wait_job(client, job_id, 30.0)["status"] == "done"
    again = client.post("/api/jobs", json={"sample": "mover"})  # room again
    assert again.status_code == 201
    assert wait_job(client, again.json()["job_id"], 30.0)["status"] == "done"

"""The server's jobs on their backends (a local child process, the default, and
`engine="dask"`) through the REST API: progress while running, PATCH recorded in
param_changes, DELETE within a second, results equal to the in-process run; pause works on
a local job and is refused with a reason on Dask; a paced job runs locally (the viewer's)
and streams its frames, and jobs a stopped server left behind end failed."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from support import results_equal

from core import make_params, open_frames, track_frames
from core.synth import render_scene, three_movers_scene, write_video
from server.app import create_app
from server.settings import Settings
from server.store import INTERRUPTED_ERROR, JobRecord, Store, utc_now


@pytest.fixture(scope="module")
def samples_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("samples")
    scene = render_scene(three_movers_scene(320, 240, 240), seed=5)
    (root / "movers").mkdir()
    write_video(root / "movers" / "video.mp4", scene.frames, 25.0)
    return root


@pytest.fixture(scope="module", params=["local", "dask"])
def client(
    request: pytest.FixtureRequest, samples_dir: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[TestClient]:
    engine = {"engine": "dask"} if request.param == "dask" else {}
    if request.param == "dask":
        pytest.importorskip("distributed")
    data = tmp_path_factory.mktemp("data")
    settings = Settings(
        data_dir=data,
        samples_dir=samples_dir,
        static_dir=data / "none",
        demo=False,
        viewer=False,
        workers=2,
        default_sample="movers",
        **engine,
    )
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def wait_job(client: TestClient, job_id: str, pred, timeout_s: float = 30.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = client.get(f"/api/jobs/{job_id}").json()
        if pred(job):
            return job
        time.sleep(0.02)
    raise AssertionError(f"job {job_id}: {job}")


def ended(job: dict[str, Any]) -> bool:
    return job["status"] in ("done", "failed", "cancelled")


def test_a_job_on_the_executor_reports_progress_takes_a_retune_and_matches_in_process(
    client: TestClient, samples_dir: Path
) -> None:
    job_id = client.post("/api/jobs", json={"sample": "movers", "params": {"seed": 4}}).json()[
        "job_id"
    ]
    running = wait_job(
        client, job_id, lambda j: j["status"] == "running" and 0 < j["frames_done"] < 240
    )
    runner = client.app.state.runner
    on_dask = runner._settings.engine == "dask"
    assert runner.get(job_id).runs_on == ("dask" if on_dask else "local")
    assert 0 < running["progress"] < 1
    so_far = client.get(f"/api/jobs/{job_id}/results").json()
    assert so_far["in_progress"] is True and so_far["frames"]
    paused = client.post(f"/api/jobs/{job_id}/pause")
    if on_dask:
        assert paused.status_code == 409 and "executor" in paused.json()["detail"]
    else:  # held in its process; its frames stop until it is resumed
        assert paused.status_code == 200 and paused.json()["paused"] is True
        held = client.get(f"/api/jobs/{job_id}").json()["frames_done"]
        time.sleep(0.3)
        assert client.get(f"/api/jobs/{job_id}").json()["frames_done"] == held
        assert client.post(f"/api/jobs/{job_id}/resume").json()["paused"] is False
    assert client.patch(f"/api/jobs/{job_id}/params", json={"particles": 14}).status_code == 200
    done = wait_job(client, job_id, ended)
    assert done["status"] == "done" and done["frames_done"] == 240
    doc = client.get(f"/api/jobs/{job_id}/results").json()
    assert doc["complete"] is True and doc["video"]["name"] == "movers"
    changes = doc["param_changes"]
    assert (
        len(changes) == 2
        and changes[1]["params"] == {"particles": 14}
        and 0 < changes[1]["frame"] < 240
    )

    plain = client.post("/api/jobs", json={"sample": "movers", "params": {"seed": 4}}).json()[
        "job_id"
    ]
    wait_job(client, plain, ended)
    mine = client.get(f"/api/jobs/{plain}/results").json()
    reference = track_frames(
        open_frames(samples_dir / "movers" / "video.mp4"), make_params({"seed": 4})
    )
    reference["video"]["name"] = "movers"
    assert results_equal(mine, reference)


def test_delete_stops_a_running_job_on_the_executor_within_a_second(client: TestClient) -> None:
    job_id = client.post("/api/jobs", json={"sample": "movers"}).json()["job_id"]
    wait_job(client, job_id, lambda j: j["status"] == "running" and j["frames_done"] > 0)
    asked = time.monotonic()
    cancelled = client.delete(f"/api/jobs/{job_id}").json()
    assert cancelled["status"] == "cancelled" and time.monotonic() - asked < 1.0
    doc = client.get(f"/api/jobs/{job_id}/results").json()
    assert doc["complete"] is False and doc["frames_done"] < 240


def test_a_paced_job_runs_locally_and_streams_its_frames(client: TestClient) -> None:
    """Paced and looping jobs (the viewer's) run in a local process with either engine."""
    runner = client.app.state.runner
    job_id = client.post("/api/jobs", json={"sample": "movers", "pace_fps": 50}).json()["job_id"]
    seen: list[int] = []
    unsubscribe = runner.subscribe(job_id, lambda update, frame: seen.append(update.index))
    wait_job(client, job_id, lambda j: j["status"] == "running" and j["frames_done"] > 2)
    assert runner.get(job_id).runs_on == "local"
    assert client.post(f"/api/jobs/{job_id}/pause").json()["paused"] is True
    client.delete(f"/api/jobs/{job_id}")
    unsubscribe()
    assert seen


def test_jobs_left_running_by_a_stopped_server_end_failed(
    tmp_path: Path, samples_dir: Path
) -> None:
    pytest.importorskip("distributed")
    data = tmp_path / "data"
    store = Store(data / "psotrack.sqlite3", data / "results")
    store.add_job(
        JobRecord(
            job_id="left-running",
            video_id="sample:movers",
            video_name="movers",
            sample="movers",
            status="running",
            preset="default",
            params={},
            init=None,
            pace_fps=0,
            loop=False,
            frames_done=30,
            frames_total=240,
            fps=10.0,
            passes=0,
            error=None,
            created_at=utc_now(),
            started_at=utc_now(),
            finished_at=None,
            results_file=None,
            results_complete=None,
        )
    )
    store.close()
    settings = Settings(
        data_dir=data,
        samples_dir=samples_dir,
        static_dir=data / "none",
        demo=False,
        viewer=False,
        workers=1,
        engine="dask",
    )
    with TestClient(create_app(settings)) as client:
        job = client.get("/api/jobs/left-running").json()
        assert job["status"] == "failed" and job["error"] == INTERRUPTED_ERROR
        # Its orphaned attempt, if any still runs on the cluster, reads this cancel flag.
        from distributed import Variable

        runner = client.app.state.runner
        flag = Variable("psotrack-ctl-left-running", client=runner._backends.remote.client).get(
            timeout=5
        )
        assert flag["cancel"] is True


def test_a_subscriber_sees_the_frames_of_any_running_job(client: TestClient) -> None:
    """What the viewer follows: every frame's update and image, from a local process or a
    Dask worker (there as JPEG over the event topic)."""
    runner = client.app.state.runner
    job_id = client.post("/api/jobs", json={"sample": "movers"}).json()["job_id"]
    # By frame 60 the movers have tracks, searched by a swarm every frame.
    wait_job(client, job_id, lambda j: j["status"] == "running" and j["frames_done"] > 60)
    seen: list[tuple[int, tuple[int, ...], int]] = []
    unsubscribe = runner.subscribe(
        job_id, lambda update, frame: seen.append((update.index, frame.shape, len(update.swarms)))
    )
    try:
        deadline = time.monotonic() + 20
        while len(seen) < 5:
            assert time.monotonic() < deadline, seen
            time.sleep(0.02)
    finally:
        unsubscribe()
        client.delete(f"/api/jobs/{job_id}")
    indices = [index for index, _, _ in seen]
    assert indices == sorted(indices) and len(set(indices)) == len(indices)
    assert all(shape == (240, 320, 3) for _, shape, _ in seen)
    assert any(swarms for _, _, swarms in seen)  # the swarm traces come with them

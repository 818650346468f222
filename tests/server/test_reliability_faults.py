"""Reliability under faults (README.md#operations-and-security): the server process killed hard
(SIGKILL) in the middle of an upload and of a running job, then restarted on the same data folder;
jobs whose frame source or tracker raises mid-run.

What must hold: no half-written video is listed or left on disk, the interrupted job ends
`failed` with a reason, every finished job and its results are intact, and a job whose
process crashes takes neither the other jobs, the viewer nor the API down.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import uuid
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from support import free_port, make_settings, mover_clip, serve, wait_job, wait_ready, wait_until

from server.app import create_app
from server.store import INTERRUPTED_ERROR

W, H, FRAMES = 160, 120, 40


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return mover_clip(tmp_path_factory.mktemp("clip"), W, H, FRAMES, seed=13)[0]


def test_sigkill_during_an_upload_and_a_job_then_restart(tmp_path: Path, clip: Path) -> None:
    data_dir, port = tmp_path / "data", free_port()
    videos_dir, results_dir = data_dir / "videos", data_dir / "results"
    base = f"http://127.0.0.1:{port}"
    process = serve(data_dir, port, "--no-demo", viewer_port=False, stdout=subprocess.DEVNULL)
    upload_sock = None
    try:
        wait_ready(process, base, interval_s=0.05)
        with httpx.Client(base_url=base, timeout=20) as client:
            video = client.post(
                "/api/videos", files={"file": ("mover.mp4", clip.read_bytes())}
            ).json()
            done_id = client.post("/api/jobs", json={"video_id": video["video_id"]}).json()[
                "job_id"
            ]
            assert wait_job(client, done_id, 20.0, interval_s=0.02)["status"] == "done"
            results = client.get(f"/api/jobs/{done_id}/results").json()
            mot = client.get(f"/api/jobs/{done_id}/results.mot").text
            # A job that is running when the server dies: 5 fps over 40 frames is 8 s.
            slow_id = client.post(
                "/api/jobs", json={"video_id": video["video_id"], "pace_fps": 5}
            ).json()["job_id"]
            wait_until(
                lambda: client.get(f"/api/jobs/{slow_id}").json()["frames_done"] >= 2,
                "the slow job",
                20.0,
            )

        # An upload that is half-way through its body when the server dies (chunked, no length).
        upload_sock = socket.create_connection(("127.0.0.1", port), timeout=10)
        upload_sock.sendall(
            f"POST /api/videos HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nTransfer-Encoding: chunked\r\n"
            "Content-Type: multipart/form-data; boundary=killb\r\n\r\n".encode()
        )
        head = (
            b'--killb\r\nContent-Disposition: form-data; name="file"; filename="half.mp4"\r\n\r\n'
        )
        half = head + clip.read_bytes()[: clip.stat().st_size // 2]
        upload_sock.sendall(b"%x\r\n%s\r\n" % (len(half), half))
        part = wait_until(
            lambda: [p for p in videos_dir.glob("*.part") if p.stat().st_size > 0],
            "the partial upload on disk",
            20.0,
        )
        process.send_signal(signal.SIGKILL)
        process.wait(10)
    finally:
        if upload_sock is not None:
            upload_sock.close()
        if process.poll() is None:
            process.kill()
            process.wait(10)
    assert process.returncode == -signal.SIGKILL
    assert part[0].exists()  # the kill really left a partial upload behind
    # What a kill between the rename and the database insert, or mid results write, leaves.
    orphan = videos_dir / f"{uuid.uuid4().hex}.mp4"
    shutil.copy(clip, orphan)
    stale_tmp = results_dir / f".{done_id}.json.abc123.tmp"
    stale_tmp.write_text('{"frames": [')

    process = serve(data_dir, port, "--no-demo", viewer_port=False, stdout=subprocess.DEVNULL)
    try:
        wait_ready(process, base, interval_s=0.05)
        with httpx.Client(base_url=base, timeout=20) as client:
            uploads = [v for v in client.get("/api/videos").json() if not v.get("sample")]
            assert [v["video_id"] for v in uploads] == [video["video_id"]]
            assert sorted(p.name for p in videos_dir.iterdir()) == [f"{video['video_id']}.mp4"]
            assert sorted(p.name for p in results_dir.iterdir()) == [f"{done_id}.json"]

            slow = client.get(f"/api/jobs/{slow_id}").json()
            assert slow["status"] == "failed" and slow["error"] == INTERRUPTED_ERROR, slow
            finished = client.get(f"/api/jobs/{done_id}").json()
            assert finished["status"] == "done" and finished["has_results"] is True
            assert client.get(f"/api/jobs/{done_id}/results").json() == results
            assert client.get(f"/api/jobs/{done_id}/results.mot").text == mot
            with open(results_dir / f"{done_id}.json", encoding="utf-8") as handle:
                assert json.load(handle)["complete"] is True

            again = client.post("/api/jobs", json={"video_id": video["video_id"]}).json()["job_id"]
            assert wait_job(client, again, 20.0, interval_s=0.02)["status"] == "done"
            assert client.get(f"/api/jobs/{again}/results").json()["frames"] == results["frames"]
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(10)


# Crashing jobs ------------------------------------------------------------------------------


@pytest.fixture
def crash_client(tmp_path: Path, clip: Path) -> Iterator[TestClient]:
    samples = tmp_path / "samples"
    (samples / "mover").mkdir(parents=True)
    shutil.copy(clip, samples / "mover" / "video.mp4")
    settings = make_settings(tmp_path, samples, viewer=True, viewer_port=0)
    with TestClient(create_app(settings)) as client:
        yield client


def test_a_segfault_in_one_jobs_process_fails_that_job_only(
    crash_client: TestClient, clip: Path
) -> None:
    """kill -SEGV on one job's process (what a crashing decoder or numpy does): that job
    ends failed naming the signal with its frames so far; the API, the viewer, the other
    running job and every stored result carry on."""
    client = crash_client
    runner = client.app.state.runner
    viewer = client.app.state.viewer

    def ended(job_id: str) -> dict:
        return wait_job(client, job_id, 30.0, interval_s=0.02)

    stored = client.post("/api/jobs", json={"sample": "mover"}).json()["job_id"]
    assert ended(stored)["status"] == "done"
    stored_doc = client.get(f"/api/jobs/{stored}/results").json()
    other = client.post("/api/jobs", json={"sample": "mover", "pace_fps": 20}).json()["job_id"]
    victim = client.post("/api/jobs", json={"sample": "mover", "pace_fps": 20}).json()["job_id"]
    wait_until(
        lambda: client.get(f"/api/jobs/{victim}").json()["frames_done"] >= 5, "victim frames", 20
    )
    pid = runner._live[victim].worker_pid
    other_pid = runner._live[other].worker_pid
    assert pid and other_pid and pid != other_pid and pid != os.getpid()
    viewer.follow(other)
    os.kill(pid, signal.SIGSEGV)
    job = ended(victim)
    assert job["status"] == "failed", job
    assert "SIGSEGV" in job["error"] and "crash in native code" in job["error"], job
    doc = client.get(f"/api/jobs/{victim}/results").json()
    assert doc["complete"] is False and len(doc["frames"]) >= 5
    assert [f["frame"] for f in doc["frames"]] == list(range(len(doc["frames"])))
    assert client.get("/api/health").status_code == 200
    shown = viewer.pushed
    wait_until(lambda: viewer.pushed > shown + 3, "the viewer still showing the other job", 20)
    assert ended(other)["status"] == "done"
    assert client.get(f"/api/jobs/{stored}/results").json() == stored_doc
    more = [client.post("/api/jobs", json={"sample": "mover"}).json()["job_id"] for _ in range(2)]
    for job_id in more:
        assert ended(job_id)["status"] == "done"


def test_status_watcher_and_subscriber_errors_are_contained(crash_client: TestClient) -> None:
    client = crash_client
    runner = client.app.state.runner

    def broken(*_args) -> None:
        raise RuntimeError("a broken observer")

    unwatch = runner.events.subscribe(broken)
    try:
        job_id = client.post("/api/jobs", json={"sample": "mover", "pace_fps": 200}).json()[
            "job_id"
        ]
        with contextlib.suppress(
            Exception
        ):  # it may have ended already; then the watcher is the test
            runner.subscribe(job_id, broken)
        job = wait_until(
            lambda: (
                (j := client.get(f"/api/jobs/{job_id}").json())["status"] in ("done", "failed")
                and j
            ),
            "the observed job",
            20.0,
        )
        assert job["status"] == "done", job
    finally:
        unwatch()

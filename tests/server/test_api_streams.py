"""POST /api/streams against a real `psotrack serve` and the MJPEG camera fixture: start,
follow with `since`, retune, a camera that goes away and comes back, cancel, refusals."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from mjpeg_server import MjpegServer
from support import assert_error, serving, wait_until


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[httpx.Client]:
    """A server that allows the host name 'localhost' only (not the address 127.0.0.1
    spelled out), one stream at a time."""
    data = tmp_path_factory.mktemp("streams")
    with (
        serving(
            data, "--no-demo", "--allow-stream-hosts", "localhost", "--max-streams", "1"
        ) as base,
        httpx.Client(base_url=base, timeout=30) as client,
    ):
        yield client


def local(camera: MjpegServer, path: str = "/stream.mjpg") -> str:
    return f"http://localhost:{camera.port}{path}"


def test_refused_hosts_answer_403_and_open_no_connection(
    api: httpx.Client, camera: MjpegServer
) -> None:
    before, jobs = camera.accepts, len(api.get("/api/jobs").json())
    refused = [
        f"http://127.0.0.1:{camera.port}/stream.mjpg",  # the same camera, by an unlisted name
        f"http://localhost@127.0.0.1:{camera.port}/stream.mjpg",  # userinfo is not the host
        "http://169.254.169.254/latest/meta-data/",
        "device:0",
    ]
    for url in refused:
        detail = assert_error(api.post("/api/streams", json={"url": url}), 403)
        assert "not allowed" in detail, detail
    assert camera.accepts == before  # nothing was connected to
    # A redirect from the allowed host to an unlisted one: refused, and its target untouched.
    elsewhere = f"http://127.0.0.1:{camera.port}/stream.mjpg"
    response = api.post("/api/streams", json={"url": local(camera, f"/redirect?to={elsewhere}")})
    assert_error(response, 403, "redirected", "127.0.0.1")
    assert camera.accepts == before + 1  # the redirect's request, and no other
    assert len(api.get("/api/jobs").json()) == jobs  # and no job was made


def test_bad_streams_are_named(api: httpx.Client, camera: MjpegServer) -> None:
    assert_error(api.post("/api/streams", json={"url": "ftp://localhost/x"}), 422, "scheme")
    assert_error(api.post("/api/streams", json={"url": "http://local host/"}), 422, "characters")
    response = api.post("/api/streams", json={"url": local(camera), "params": {"particles": -1}})
    assert_error(response, 422, "particles")
    response = api.post("/api/streams", json={"url": local(camera, "/not-a-stream")})
    assert_error(response, 502, "not an MJPEG stream", "text/plain")
    response = api.post("/api/streams", json={"url": f"http://localhost:{_closed_port()}/"})
    assert_error(response, 502, "refused")


def _closed_port() -> int:
    from support import free_port

    return free_port()


def test_streams_are_off_without_the_flag(tmp_path: Path, camera: MjpegServer) -> None:
    before = camera.accepts
    with serving(tmp_path, "--no-demo") as base:
        response = httpx.post(base + "/api/streams", json={"url": local(camera)}, timeout=30)
    assert_error(response, 403, "--allow-stream-hosts")
    assert camera.accepts == before


def test_a_stream_job_follows_retunes_survives_a_drop_and_cancels(
    api: httpx.Client, camera: MjpegServer
) -> None:
    response = api.post("/api/streams", json={"url": local(camera), "name": "door cam"})
    assert response.status_code == 201, response.text
    job = response.json()
    job_id = job["job_id"]
    assert job["status"] == "running" and job["video_name"] == "door cam"
    assert job_id in [j["job_id"] for j in api.get("/api/jobs").json()]
    # One stream at a time on this server.
    assert_error(api.post("/api/streams", json={"url": local(camera)}), 429, "limit", "1")

    def results(since: int | None = None) -> dict:
        params = {} if since is None else {"since": since}
        response = api.get(f"/api/jobs/{job_id}/results", params=params)
        assert response.status_code == 200, response.text
        return response.json()

    # Follow: each read gives the frames from `since` on, in order, and where to go on.
    wait_until(lambda: results()["frames_done"] >= 10, "ten tracked frames", 60)
    since, followed = 0, []
    for _ in range(4):
        doc = results(since)
        numbers = [f["frame"] for f in doc["frames"]]
        assert numbers == sorted(numbers) and all(n >= since for n in numbers)
        followed += numbers
        since = doc["next_since"]
        assert not numbers or since == numbers[-1] + 1
        time.sleep(0.3)
    assert followed == sorted(set(followed)) and len(followed) >= 10
    assert doc["live"] and doc["video"]["width"] == 640 and doc["video"]["height"] == 480
    assert doc["in_progress"] and not doc["complete"]

    # Retune: the change applies from a frame after it was posted.
    response = api.patch(f"/api/jobs/{job_id}/params", json={"particles": 33})
    assert response.status_code == 200 and response.json()["params"]["particles"] == 33
    posted_at = results()["next_since"]
    wait_until(lambda: len(results()["param_changes"]) > 1, "the change to apply", 30)
    change = results()["param_changes"][-1]
    assert change["params"] == {"particles": 33} and change["frame"] >= posted_at
    assert api.get(f"/api/jobs/{job_id}").json()["params"]["particles"] == 33
    assert_error(api.patch(f"/api/jobs/{job_id}/params", json={"particles": 0}), 422, "particles")

    # The camera goes away for a second and comes back: a gap, then tracking resumes.
    accepts = camera.accepts
    last_before = results()["next_since"] - 1
    camera.stop()
    time.sleep(1.0)
    camera.start()
    doc = wait_until(
        lambda: (d := results())["gaps"] and d["stream"]["reconnects"] == 1 and d, "a gap", 60
    )
    gap = doc["gaps"][0]
    assert gap["from_frame"] > last_before - 30 and gap["to_frame"] >= gap["from_frame"]
    assert gap["reason"]
    assert camera.accepts == accepts + 1
    after = wait_until(
        lambda: [
            f
            for f in results(gap["to_frame"] + 1)["frames"]
            if any(t["state"] == "tracked" for t in f["tracks"])
        ],
        "tracked boxes after the gap",
        60,
    )
    assert all(f["frame"] > gap["to_frame"] for f in after)
    assert not [
        f for f in results()["frames"] if gap["from_frame"] <= f["frame"] <= gap["to_frame"]
    ]

    # Cancel: the job ends and keeps its last window as its results.
    response = api.delete(f"/api/jobs/{job_id}")
    assert response.status_code == 200 and response.json()["status"] == "cancelled"
    final = results()
    assert final["complete"] is False and final["gaps"] == doc["gaps"][:1] + final["gaps"][1:]
    assert final["frames_done"] >= doc["frames_done"]
    assert [f["frame"] for f in results(gap["to_frame"] + 1)["frames"]][0] > gap["to_frame"]
    assert_error(api.delete(f"/api/jobs/{job_id}"), 409)


def test_since_applies_to_file_jobs_too(api: httpx.Client) -> None:
    from support import wait_job

    job = api.post("/api/jobs", json={"sample": "occlusion", "init": [32, 220, 64, 40]}).json()
    assert wait_job(api, job["job_id"], 120)["status"] == "done"
    whole = api.get(f"/api/jobs/{job['job_id']}/results").json()
    tail = api.get(f"/api/jobs/{job['job_id']}/results", params={"since": 100}).json()
    assert [f["frame"] for f in tail["frames"]] == list(range(100, 150))
    assert tail["frames"] == whole["frames"][100:] and tail["tracks"] == whole["tracks"]
    assert_error(api.get(f"/api/jobs/{job['job_id']}/results", params={"since": -1}), 422)

"""Stream jobs are jobs: against a real `psotrack serve` (with its viewer) and the MJPEG
camera fixture, a stream job is retuned by PATCH (the change recorded at a frame, and the
tracker tracking with it), paused (its progress stops while the camera's frames are dropped
and counted), stepped and resumed, reported on the event stream, followed by the viewer
(frames, boxes, swarm; its sliders retune it), and its newest frames are served for the
results page."""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Iterator
from typing import Any

import cv2
import httpx
import numpy as np
import pytest
from mjpeg_server import MjpegServer
from support import assert_error, serving, wait_until
from viser_client import ViserProtocolClient


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[httpx.Client]:
    data = tmp_path_factory.mktemp("stream-jobs")
    with (
        serving(data, "--no-demo", "--allow-stream-hosts", "localhost", viewer=True) as base,
        httpx.Client(base_url=base, timeout=30) as client,
    ):
        yield client


@pytest.fixture()
def stream_job(api: httpx.Client, camera: MjpegServer) -> Iterator[str]:
    """A running stream job over the camera (multi-target), cancelled afterwards."""
    url = f"http://localhost:{camera.port}/stream.mjpg"
    response = api.post("/api/streams", json={"url": url, "name": "yard"})
    assert response.status_code == 201, response.text
    job_id = response.json()["job_id"]
    yield job_id
    api.delete(f"/api/jobs/{job_id}")


def results(api: httpx.Client, job_id: str, since: int | None = None) -> dict[str, Any]:
    response = api.get(
        f"/api/jobs/{job_id}/results", params={} if since is None else {"since": since}
    )
    assert response.status_code == 200, response.text
    return response.json()


def tracked_per_frame(frames: list[dict[str, Any]]) -> float:
    if not frames:
        return 0.0
    tracked = sum(1 for f in frames for t in f["tracks"] if t["state"] == "tracked")
    return tracked / len(frames)


def test_patch_retunes_a_running_stream_and_the_tracker_uses_it(
    api: httpx.Client, stream_job: str
) -> None:
    # three_movers: three rectangles move from about frame 30 on (the camera starts the clip
    # at frame 0 for each connection), so a few frames later about three boxes are tracked.
    before = wait_until(
        lambda: (f := results(api, stream_job)["frames"]) and tracked_per_frame(f[-10:]) >= 1.5,
        "the movers tracked",
        60,
        interval_s=0.2,
    )
    assert before
    # No candidate reaches a fitness threshold of 1000 (1/D of two histograms, capped
    # there): from the frame the change applies on, no track stays tracked (lost tracks
    # following a motion detection of their colours would be tracked there: off too).
    retune = {"fitness_threshold": 1000, "lost_follow_found": False}
    response = api.patch(f"/api/jobs/{stream_job}/params", json=retune)
    assert response.status_code == 200, response.text
    assert response.json()["params"]["fitness_threshold"] == 1000
    posted_before = results(api, stream_job)["next_since"]
    change = wait_until(
        lambda: [c for c in results(api, stream_job)["param_changes"][1:]],
        "the change to apply",
        30,
        interval_s=0.1,
    )[-1]
    assert change["params"] == retune
    assert change["frame"] >= posted_before
    applied = change["frame"]
    after = wait_until(
        lambda: len(f := results(api, stream_job, applied + 3)["frames"]) >= 20 and f,
        "20 frames tracked with the change",
        60,
        interval_s=0.2,
    )
    # Births still happen (a new track is tracked on its first frame), nothing more.
    assert tracked_per_frame(after) < 0.3, after[:5]
    job = api.get(f"/api/jobs/{stream_job}").json()
    assert job["params"]["fitness_threshold"] == 1000 and job["status"] == "running"
    # All or nothing, as for files.
    assert_error(api.patch(f"/api/jobs/{stream_job}/params", json={"particles": 0}), 422)


def test_pause_drops_and_counts_frames_step_takes_one_resume_goes_on(
    api: httpx.Client, stream_job: str
) -> None:
    wait_until(lambda: results(api, stream_job)["frames_done"] >= 5, "frames", 60)
    response = api.post(f"/api/jobs/{stream_job}/pause")
    assert response.status_code == 200, response.text
    assert response.json()["paused"] is True
    held = results(api, stream_job)
    time.sleep(1.0)  # the camera sends about 25 frames meanwhile
    still = results(api, stream_job)
    assert still["frames_done"] == held["frames_done"]
    assert [f["frame"] for f in still["frames"]] == [f["frame"] for f in held["frames"]]
    # The camera is still read: what the job does not take is dropped and counted.
    assert still["stream"]["received_frames"] >= held["stream"]["received_frames"] + 10
    assert still["stream"]["dropped_frames"] >= held["stream"]["dropped_frames"] + 10
    assert api.get(f"/api/jobs/{stream_job}").json()["paused"] is True

    # Step: exactly one more frame, the newest the camera sent (not the one paused on).
    stepped = api.post(f"/api/jobs/{stream_job}/step").json()
    assert stepped["frames_done"] == held["frames_done"] + 1
    after_step = results(api, stream_job)
    assert after_step["frames_done"] == held["frames_done"] + 1
    newest = after_step["frames"][-1]["frame"]
    assert newest > held["frames"][-1]["frame"] + 10  # the frames in between were dropped

    resumed = api.post(f"/api/jobs/{stream_job}/resume").json()
    assert resumed["paused"] is False
    wait_until(
        lambda: results(api, stream_job)["frames_done"] >= after_step["frames_done"] + 10,
        "progress after resume",
        30,
    )

    # Paced at 4 fps, below the camera's 25: about 4 frames a second are tracked, the rest
    # dropped and counted.
    response = api.put(f"/api/jobs/{stream_job}/pace", json={"pace_fps": 4})
    assert response.status_code == 200 and response.json()["pace_fps"] == 4
    time.sleep(0.5)  # the frame in flight at the change
    start = results(api, stream_job)
    time.sleep(2.0)
    paced = results(api, stream_job)
    assert 3 <= paced["frames_done"] - start["frames_done"] <= 10
    assert paced["stream"]["dropped_frames"] >= start["stream"]["dropped_frames"] + 25


def test_events_and_frames_of_a_stream_job(api: httpx.Client, camera: MjpegServer) -> None:
    """The event stream reports a stream job's start, progress, a retune and its end, and
    its newest frames are served as JPEG under its video id."""
    seen: list[tuple[str, dict[str, Any]]] = []
    events_client = httpx.Client(base_url=api.base_url, timeout=30)

    def listen() -> None:
        with (
            contextlib.suppress(httpx.HTTPError),
            events_client.stream("GET", "/api/events") as response,
        ):
            kind = ""
            for line in response.iter_lines():
                if line.startswith("event: "):
                    kind = line[7:]
                elif line.startswith("data: "):
                    seen.append((kind, json.loads(line[6:])))

    listener = threading.Thread(target=listen, daemon=True)
    listener.start()
    time.sleep(0.5)
    url = f"http://localhost:{camera.port}/stream.mjpg"
    job_id = api.post("/api/streams", json={"url": url}).json()["job_id"]
    try:

        def events(kind: str) -> list[dict[str, Any]]:
            return [d for k, d in seen if k == kind and d.get("job_id") == job_id]

        wait_until(lambda: events("progress"), "a progress event", 30)
        api.patch(f"/api/jobs/{job_id}/params", json={"particles": 31})
        posted = wait_until(lambda: events("params"), "the params event", 10)
        assert posted[0]["params"]["particles"] == 31
        applied = wait_until(lambda: events("applied"), "the applied event", 10)
        assert applied[0]["params"] == {"particles": 31} and applied[0]["frame"] >= 0

        # The newest frames as JPEG, the pictures the camera sent (640x480, not blank). They
        # are encoded only once someone asks: the first ask may find only the very newest.
        api.get(f"/api/videos/stream:{job_id}/frames/0")
        time.sleep(0.3)
        newest = results(api, job_id)["window"]["last_frame"]
        response = api.get(f"/api/videos/stream:{job_id}/frames/{newest}")
        assert response.status_code == 200, response.text
        assert response.headers["content-type"] == "image/jpeg"
        image = cv2.imdecode(np.frombuffer(response.content, np.uint8), cv2.IMREAD_COLOR)
        assert image.shape == (480, 640, 3) and image.std() > 5
        assert_error(api.get(f"/api/videos/stream:{job_id}/frames/999999"), 404, "not kept")
    finally:
        api.delete(f"/api/jobs/{job_id}")
    ended = wait_until(
        lambda: [d for d in events("status") if d["status"] == "cancelled"], "its end", 10
    )
    assert ended[0]["frames_done"] > 0
    events_client.close()  # ends the listener's stream (else it holds the server's stop)
    assert_error(api.get(f"/api/videos/stream:{job_id}/frames/0"), 404, "only while it runs")
    # Its last window stays as its results; a stream is not recorded, so no annotated video.
    assert results(api, job_id)["frames"]
    assert_error(api.get(f"/api/jobs/{job_id}/video"), 409, "not recorded")


def test_the_viewer_follows_a_stream_job_and_its_sliders_retune_it(
    api: httpx.Client, stream_job: str
) -> None:
    info = api.get("/api/viewer").json()
    assert info["enabled"], info
    updated: list[str] = []  # scene nodes updated, in order

    def on_message(message: dict[str, Any]) -> None:
        if message.get("type") == "SceneNodeUpdateMessage":
            updated.append(str(message.get("name")))

    client = ViserProtocolClient(f"ws://127.0.0.1:{info['port']}/", on_message=on_message)
    try:
        assert client.replay_done.wait(10)
        t0 = time.monotonic()
        # The viewer follows the newest running job by itself: the stream's frames arrive,
        # with each frame's particle windows and, once the movers are tracked, their boxes.
        wait_until(lambda: client.images_since(t0) >= 10, "ten frames in the viewer", 30)
        wait_until(lambda: "/overlay/particles" in updated, "the swarm drawn", 30)
        wait_until(lambda: any(n.startswith("/tracks/") for n in updated), "a box drawn", 60)
        # A slider retunes the stream job from its next frame, as for a file.
        client.set_value("iterations", 5)
        wait_until(
            lambda: api.get(f"/api/jobs/{stream_job}").json()["params"]["iterations"] == 5,
            "iterations posted",
            10,
        )
        change = wait_until(
            lambda: [
                c
                for c in results(api, stream_job)["param_changes"][1:]
                if c["params"].get("iterations") == 5
            ],
            "the change applied",
            10,
        )[0]
        # (the change is recorded as its frame starts, the frame once it is tracked)
        frames = wait_until(
            lambda: results(api, stream_job, change["frame"])["frames"], "its frame", 10
        )
        assert frames[0]["frame"] == change["frame"]
        # The pause button holds the stream job as the API's pause does.
        client.click("Pause")
        wait_until(lambda: api.get(f"/api/jobs/{stream_job}").json()["paused"], "paused", 10)
        client.click("Play")
        wait_until(lambda: not api.get(f"/api/jobs/{stream_job}").json()["paused"], "playing", 10)
    finally:
        client.close()

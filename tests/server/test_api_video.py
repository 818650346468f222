"""`/api/jobs/{id}/video`: a job's annotated MP4 against a real `psotrack serve` (uvicorn).

409 while the job runs; rendered on the first request, then served from the cache; Range
requests for seeking; a POST that starts a render and a progress endpoint that follows it,
while the server keeps answering; the swarm overlay re-run for a job with a detections file.
The videos are decoded back with OpenCV (the server writes them with PyAV).
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import httpx
import pytest
from support import assert_error, serving, wait_job, wait_until

from core.synth import render_scene, tiny_scene, write_video

CLIP_FRAMES = 150  # samples/three_movers


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    data = tmp_path_factory.mktemp("data")
    with serving(data, "--no-demo") as base:
        yield base, data


@pytest.fixture(scope="module")
def client(server: tuple[str, Path]) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server[0], timeout=60) as c:
        yield c


@pytest.fixture(scope="module")
def done_job(client: httpx.Client) -> str:
    """A finished job on three_movers; while it ran, every video endpoint answered 409."""
    answer = client.post("/api/jobs", json={"sample": "three_movers", "pace_fps": 60})
    assert answer.status_code == 201, answer.text
    job_id = answer.json()["job_id"]
    wait_job(client, job_id, statuses=("running",), timeout_s=30)
    assert_error(client.get(f"/api/jobs/{job_id}/video"), 409, "running", "once the job has ended")
    assert_error(client.post(f"/api/jobs/{job_id}/video"), 409, "running")
    assert_error(client.get(f"/api/jobs/{job_id}/video/progress"), 409, "running")
    assert wait_job(client, job_id, timeout_s=60)["status"] == "done"
    return job_id


def _decode(data: bytes, tmp_path: Path) -> tuple[int, float]:
    path = tmp_path / "got.mp4"
    path.write_bytes(data)
    capture = cv2.VideoCapture(str(path))
    frames = 0
    while capture.read()[0]:
        frames += 1
    return frames, capture.get(cv2.CAP_PROP_FPS)


def test_video_is_rendered_once_then_served_from_the_cache_with_ranges(
    client: httpx.Client, server: tuple[str, Path], done_job: str, tmp_path: Path
) -> None:
    url = f"/api/jobs/{done_job}/video"
    assert client.get(f"{url}/progress").json()["state"] == "none"
    first = client.get(url)
    assert first.status_code == 200, first.text
    assert first.headers["content-type"] == "video/mp4"
    assert first.headers["x-psotrack-render"] == "rendered"
    assert first.headers["accept-ranges"] == "bytes"
    assert _decode(first.content, tmp_path) == (CLIP_FRAMES, 25.0)
    cached = sorted((server[1] / "results").glob(f"{done_job}.video-*.mp4"))
    assert [p.name for p in cached] == [f"{done_job}.video-v1-t40-i1-l1-s0.mp4"]
    written = cached[0].stat().st_mtime_ns

    again = client.get(url)
    assert again.status_code == 200 and again.headers["x-psotrack-render"] == "cached"
    assert again.content == first.content
    assert cached[0].stat().st_mtime_ns == written  # not rendered again

    part = client.get(url, headers={"Range": "bytes=100-1099"})
    assert part.status_code == 206
    assert part.headers["content-range"] == f"bytes 100-1099/{len(first.content)}"
    assert part.content == first.content[100:1100]

    progress = client.get(f"{url}/progress").json()
    assert progress["state"] == "ready" and progress["progress"] == 1.0
    assert progress["frames_total"] == CLIP_FRAMES and progress["size_bytes"] == len(first.content)
    assert client.post(url).status_code == 200  # already cached: nothing to start


def test_post_starts_a_render_that_progress_follows_while_the_server_answers(
    client: httpx.Client, done_job: str, tmp_path: Path
) -> None:
    options = "trails=0&ids=false&lost=false"
    started = client.post(f"/api/jobs/{done_job}/video?{options}")
    assert started.status_code == 202, started.text
    body = started.json()
    assert body["state"] in ("queued", "rendering") and body["frames_total"] == CLIP_FRAMES
    assert started.headers["location"] == body["url"]
    assert "trails=0" in body["url"] and "ids=false" in body["url"]
    # A second POST while it renders joins the same render.
    assert client.post(f"/api/jobs/{done_job}/video?{options}").status_code == 202

    latencies: list[float] = []
    stop = threading.Event()

    def ping() -> None:
        with httpx.Client(base_url=str(client.base_url), timeout=10) as other:
            while not stop.is_set():
                began = time.perf_counter()
                assert other.get("/api/health").status_code == 200
                latencies.append(time.perf_counter() - began)
                time.sleep(0.02)

    pinger = threading.Thread(target=ping)
    pinger.start()
    seen: list[dict] = []
    try:
        final = wait_until(
            lambda: (
                (
                    seen.append(client.get(f"/api/jobs/{done_job}/video/progress?{options}").json())
                    or seen[-1]["state"] in ("ready", "failed")
                )
                and seen[-1]
            ),
            "the render to end",
            timeout_s=120,
            interval_s=0.05,
        )
    finally:
        stop.set()
        pinger.join()
    assert final["state"] == "ready", final
    middle = [s["frames_done"] for s in seen if s["state"] == "rendering"]
    assert any(0 < done < CLIP_FRAMES for done in middle), seen
    assert middle == sorted(middle)
    assert latencies and max(latencies) < 1.0, f"health took up to {max(latencies):.2f} s"
    video = client.get(final["url"])
    assert video.headers["x-psotrack-render"] == "cached"
    assert _decode(video.content, tmp_path)[0] == CLIP_FRAMES


def test_unknown_jobs_and_bad_options(client: httpx.Client, done_job: str) -> None:
    for answer in (
        client.get("/api/jobs/nope/video"),
        client.post("/api/jobs/nope/video"),
        client.get("/api/jobs/nope/video/progress"),
    ):
        assert_error(answer, 404, "nope")
    assert_error(client.get(f"/api/jobs/{done_job}/video?trails=-1"), 422, "trails")
    assert_error(client.get(f"/api/jobs/{done_job}/video?trails=5000"), 422, "trails")
    assert_error(client.post(f"/api/jobs/{done_job}/video?swarm=maybe"), 422, "swarm")


def test_swarm_overlay_of_a_job_with_a_detections_file(
    client: httpx.Client, tmp_path: Path
) -> None:
    """The overlay re-runs the job exactly, detections included: no frame differs."""
    spec = tiny_scene(160, 120, 30)
    scene = render_scene(spec, seed=2)
    clip = write_video(tmp_path / "mover.mp4", scene.frames, spec.fps)
    with clip.open("rb") as handle:
        video = client.post("/api/videos", files={"file": ("mover.mp4", handle, "video/mp4")})
    assert video.status_code == 201, video.text
    lines = [
        f"{int(f) + 1},-1,{x:.1f},{y:.1f},{w:.1f},{h:.1f},0.9"
        for f, _, x, y, w, h in scene.gt[:, :6]
    ]
    job = client.post(
        "/api/jobs",
        data={
            "job": json.dumps(
                {"video_id": video.json()["video_id"], "params": {"births": "detector"}}
            )
        },
        files={"detections": ("det.txt", "\n".join(lines).encode(), "text/plain")},
    )
    assert job.status_code == 201, job.text
    job_id = job.json()["job_id"]
    assert wait_job(client, job_id)["status"] == "done"
    doc = client.get(f"/api/jobs/{job_id}/results").json()
    assert any(t["state"] == "tracked" for f in doc["frames"] for t in f["tracks"])
    assert client.post(f"/api/jobs/{job_id}/video?swarm=true").status_code == 202
    final = wait_until(
        lambda: (
            p
            if (p := client.get(f"/api/jobs/{job_id}/video/progress?swarm=true").json())["state"]
            in ("ready", "failed")
            else None
        ),
        "the swarm render",
        timeout_s=60,
    )
    assert final["state"] == "ready" and final["swarm_note"] is None, final
    plain = client.get(f"/api/jobs/{job_id}/video")
    swarm = client.get(f"/api/jobs/{job_id}/video?swarm=true")
    assert plain.status_code == swarm.status_code == 200
    assert plain.content != swarm.content

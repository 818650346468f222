"""POST /api/streams over HLS against a real `psotrack serve` and the HLS fixture server: a
master playlist tracked where the clip's known box is, a live playlist followed through a
server restart, and segments on a host the allow list does not name (refused, never
connected to)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from hls_server import HlsServer
from support import assert_error, iou, serving, wait_job, wait_until

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "samples" / "three_movers"


@pytest.fixture(scope="module")
def hls() -> Iterator[HlsServer]:
    server = HlsServer(SAMPLE / "video.mp4", max_frames=100).start()  # four 1 s segments
    yield server
    server.stop()


@pytest.fixture(scope="module")
def elsewhere() -> Iterator[HlsServer]:
    """An HLS server on 127.0.0.2, which the allow list does not name."""
    server = HlsServer(SAMPLE / "video.mp4", max_frames=25, host="127.0.0.2").start()
    yield server
    server.stop()


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[httpx.Client]:
    """A server that allows the host name 'localhost' only."""
    data = tmp_path_factory.mktemp("hls")
    with (
        serving(
            data, "--no-demo", "--allow-stream-hosts", "localhost", "--max-streams", "2"
        ) as base,
        httpx.Client(base_url=base, timeout=30) as client,
    ):
        yield client


def by_name(server: HlsServer, name: str) -> str:
    return server.url(name, host="localhost")


def ground_truth() -> dict[tuple[int, int], tuple[float, float, float, float]]:
    """(frame from 0, target id) -> the sample's true box."""
    boxes = {}
    for line in (SAMPLE / "gt" / "gt.txt").read_text().splitlines():
        frame, target, x, y, w, h = (float(v) for v in line.split(",")[:6])
        boxes[int(frame) - 1, int(target)] = (x, y, w, h)
    return boxes


def test_a_master_playlist_is_tracked_where_the_clips_box_is(
    api: httpx.Client, hls: HlsServer
) -> None:
    truth = ground_truth()
    body = {"url": by_name(hls, "master.m3u8"), "name": "hls vod", "init": list(truth[0, 1])}
    response = api.post("/api/streams", json=body)
    assert response.status_code == 201, response.text
    job = wait_job(api, response.json()["job_id"], 60)
    assert job["status"] == "done", job  # EXT-X-ENDLIST ends the stream
    doc = api.get(f"/api/jobs/{job['job_id']}/results").json()
    # The 640x480 variant was chosen (the 320x240 and 1920x1080 ones do not exist).
    assert doc["video"]["width"] == 640 and doc["video"]["height"] == 480
    numbers = [f["frame"] for f in doc["frames"]]
    assert numbers == sorted(set(numbers)) and numbers[-1] <= 99 and len(numbers) >= 60
    assert doc["complete"] and doc["gaps"] == []
    # Frame numbers are the clip's: the box lies on the sample's known box for that frame.
    # (Before frame 50, where the movers start to cross: the file's own run drifts off there.)
    early = [f for f in doc["frames"] if f["frame"] < 50]
    overlaps = [
        (iou(track["box"], truth[frame["frame"], 1]), frame["frame"])
        for frame in early
        for track in frame["tracks"]
        if track["id"] == 1 and track["state"] == "tracked"
    ]
    assert len(early) >= 30 and len(overlaps) >= 0.9 * len(early)
    assert sum(o >= 0.5 for o, _ in overlaps) >= 0.9 * len(overlaps), sorted(overlaps)[:10]


def test_a_live_playlist_is_followed_through_a_server_restart(
    api: httpx.Client, hls: HlsServer
) -> None:
    response = api.post("/api/streams", json={"url": by_name(hls, "live.m3u8")})
    assert response.status_code == 201, response.text
    job_id = response.json()["job_id"]

    def results(since: int | None = None) -> dict:
        params = {} if since is None else {"since": since}
        return api.get(f"/api/jobs/{job_id}/results", params=params).json()

    # Motion births on the live frames: the movers become tracks.
    wait_until(
        lambda: any(t["state"] == "tracked" for f in results()["frames"] for t in f["tracks"]),
        "tracked boxes",
        30,
    )
    hls.stop()
    try:
        wait_until(lambda: not results()["stream"]["connected"], "the drop to be noticed", 15)
    finally:
        hls.start()
    doc = wait_until(
        lambda: (d := results())["stream"]["reconnects"] == 1 and d, "a reconnection", 30
    )
    gap = [g for g in doc["gaps"] if "DISCONTINUITY" not in g["reason"]][0]
    assert gap["to_frame"] >= gap["from_frame"] and gap["reason"]
    wait_until(lambda: results(gap["to_frame"] + 1)["frames"], "frames after the gap", 30)
    response = api.delete(f"/api/jobs/{job_id}")
    assert response.status_code == 200 and response.json()["status"] == "cancelled"


def test_segments_on_a_host_not_allowed_are_refused_and_never_connected(
    api: httpx.Client, hls: HlsServer, elsewhere: HlsServer
) -> None:
    jobs = len(api.get("/api/jobs").json())
    base = f"http://127.0.0.2:{elsewhere.port}"
    response = api.post("/api/streams", json={"url": by_name(hls, f"elsewhere.m3u8?to={base}")})
    assert_error(response, 403, "segment 0", "127.0.0.2", "not allowed")
    response = api.post("/api/streams", json={"url": by_name(hls, f"redirected.m3u8?to={base}")})
    assert_error(response, 403, "redirected", "127.0.0.2", "not allowed")
    assert len(api.get("/api/jobs").json()) == jobs
    # A live playlist that moves its segments there later: the job fails, saying why.
    response = api.post("/api/streams", json={"url": by_name(hls, "live.m3u8")})
    assert response.status_code == 201, response.text
    job_id = response.json()["job_id"]
    hls.live_base = base
    try:
        job = wait_job(api, job_id, 30)
    finally:
        hls.live_base = ""
    assert job["status"] == "failed"
    assert "127.0.0.2" in job["error"] and "not allowed" in job["error"], job["error"]
    assert elsewhere.accepts == 0

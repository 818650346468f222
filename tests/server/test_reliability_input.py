"""Reliability under bad input (README.md#operations-and-security), in-process: hostile and broken
uploads, job requests that cannot be served, and a video that turns out corrupt half-way through a
job.

Every refusal is a 4xx whose `detail` names what was wrong, and leaves no file behind in
the data folder.
"""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from support import assert_error, make_settings, mover_clip, sample_folder, wait_job

from core.frames import count_frames, open_frames
from server.app import create_app
from server.settings import Settings

W, H, FRAMES = 160, 120, 40
DB_FILES = {"psotrack.sqlite3", "psotrack.sqlite3-wal", "psotrack.sqlite3-shm"}


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return mover_clip(tmp_path_factory.mktemp("clip"), W, H, FRAMES, seed=11)[0]


@pytest.fixture(scope="module")
def samples_dir(tmp_path_factory: pytest.TempPathFactory, clip: Path) -> Path:
    return sample_folder(tmp_path_factory.mktemp("samples"), {"mover": clip})


def data_files(settings: Settings) -> list[str]:
    """Every file in the data folder except SQLite's own, relative to it."""
    return sorted(
        str(p.relative_to(settings.data_dir))
        for p in settings.data_dir.rglob("*")
        if p.is_file() and p.name not in DB_FILES
    )


def post_file(client: TestClient, content: bytes, filename: str = "clip.mp4"):
    return client.post("/api/videos", files={"file": (filename, content, "video/mp4")})


def raw_multipart(
    filename: bytes, content: bytes, boundary: bytes = b"relbound"
) -> tuple[bytes, dict]:
    """A multipart body with the file name's bytes exactly as given (httpx would escape them)."""
    body = (
        b"--"
        + boundary
        + b'\r\nContent-Disposition: form-data; name="file"; filename="'
        + filename
        + b'"\r\nContent-Type: video/mp4\r\n\r\n'
        + content
        + b"\r\n--"
        + boundary
        + b"--\r\n"
    )
    return body, {"content-type": "multipart/form-data; boundary=" + boundary.decode()}


def uploads_listed(client: TestClient) -> list[dict]:
    return [v for v in client.get("/api/videos").json() if not v.get("sample")]


# Uploads ------------------------------------------------------------------------------


def test_undecodable_uploads_are_refused_and_leave_nothing(
    client: TestClient, settings: Settings, clip: Path
) -> None:
    whole = clip.read_bytes()
    cases = [
        (b"this is not a video\n" * 200, 415, "not a decodable video"),
        (
            whole[: len(whole) // 2],
            415,
            "not a decodable video",
        ),  # truncated: the mp4 index is lost
        (b"", 422, "empty"),
    ]
    for content, status, words in cases:
        assert_error(post_file(client, content), status, words)
        assert data_files(settings) == [], (words, data_files(settings))
    assert uploads_listed(client) == []


@pytest.mark.parametrize(
    ("limit", "words"),
    [
        ({"max_video_width": W - 1}, [f"{W}x{H}", f"{W - 1}x4096"]),
        ({"max_video_height": H - 1}, [f"{W}x{H}", f"4096x{H - 1}"]),
        ({"max_video_frames": 10}, ["more than 10 frames"]),
    ],
)
def test_videos_over_the_configured_limits_are_refused(
    tmp_path: Path, samples_dir: Path, clip: Path, limit: dict, words: list[str], monkeypatch
) -> None:
    from core import frames as frames_mod

    decoded = []
    real_iter = frames_mod.VideoFileSource.__iter__

    settings = make_settings(tmp_path, samples_dir, **limit)

    def counting_iter(self):  # counts the upload's frames only (other tests' threads may decode)
        for frame in real_iter(self):
            if settings.videos_dir in self.path.parents:
                decoded.append(1)
            yield frame

    monkeypatch.setattr(frames_mod.VideoFileSource, "__iter__", counting_iter)
    with TestClient(create_app(settings)) as client:
        decoded.clear()
        assert_error(post_file(client, clip.read_bytes()), 422, *words)
        # Refused from the container's claims: no frame is decoded, and none in the server process
        # at all (the upload probe decodes in a child, server/decoding.py).
        assert decoded == []
        assert data_files(settings) == []
        assert uploads_listed(client) == []


def _asgi_upload(
    app, chunks: list[bytes], headers: list[tuple[bytes, bytes]], on_receive
) -> tuple[int, dict, bytes, int]:
    """POST /api/videos straight through the ASGI interface (with the lifespan running),
    feeding the body one chunk per `receive()` and calling `on_receive()` before each.
    Returns the status, headers, body and how many chunks the app pulled."""
    pulled = 0
    sent: list[dict] = []

    async def receive() -> dict:
        nonlocal pulled
        on_receive()
        if pulled < len(chunks):
            pulled += 1
            return {
                "type": "http.request",
                "body": chunks[pulled - 1],
                "more_body": pulled < len(chunks),
            }
        await asyncio.sleep(3600)  # the app does not ask again once it has answered
        return {"type": "http.disconnect"}

    async def send(message: dict) -> None:
        sent.append(message)

    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": "POST",
        "scheme": "http",
        "path": "/api/videos",
        "raw_path": b"/api/videos",
        "query_string": b"",
        "root_path": "",
        "headers": headers,
        "client": ("127.0.0.1", 5555),
        "server": ("127.0.0.1", 8000),
        "state": {},
    }

    async def main() -> None:
        async with app.router.lifespan_context(app) as state:
            if state:
                scope["state"].update(state)
            await asyncio.wait_for(app(scope, receive, send), 30)

    asyncio.run(main())
    start = next(m for m in sent if m["type"] == "http.response.start")
    body = b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")
    return start["status"], {k.decode(): v.decode() for k, v in start["headers"]}, body, pulled


def test_oversize_upload_is_refused_while_streaming(tmp_path: Path, samples_dir: Path) -> None:
    """No Content-Length: the server must stop at the limit, having written at most the limit
    plus one chunk, and without reading the rest of the body."""
    limit, chunk = 200_000, 16_384
    settings = make_settings(tmp_path, samples_dir, max_upload_bytes=limit)
    boundary = b"relbound"
    head = (
        b"--" + boundary + b'\r\nContent-Disposition: form-data; name="file"; filename="big.mp4"'
        b"\r\nContent-Type: video/mp4\r\n\r\n"
    )
    chunks = (
        [head] + [b"\x01" * chunk] * 200 + [b"\r\n--" + boundary + b"--\r\n"]
    )  # ~3.3 MB offered
    largest = 0

    def watch() -> None:
        nonlocal largest
        for path in settings.videos_dir.glob("*"):
            largest = max(largest, path.stat().st_size)

    status, _, body, pulled = _asgi_upload(
        create_app(settings),
        chunks,
        [(b"content-type", b"multipart/form-data; boundary=" + boundary), (b"host", b"127.0.0.1")],
        watch,
    )
    assert status == 413, body
    assert b"upload too large" in body and str(limit).encode() in body
    assert 0 < largest <= limit + chunk, largest
    assert pulled <= 2 + limit // chunk, f"the server read {pulled} of {len(chunks)} chunks"
    assert data_files(settings) == []


def test_announced_oversize_upload_is_refused_before_reading(
    tmp_path: Path, samples_dir: Path
) -> None:
    settings = make_settings(tmp_path, samples_dir, max_upload_bytes=100_000)
    status, _, body, pulled = _asgi_upload(
        create_app(settings),
        [b"x" * 1000] * 5,
        [(b"content-type", b"multipart/form-data; boundary=b"), (b"content-length", b"50000000")],
        lambda: None,
    )
    assert status == 413 and b"upload too large" in body
    assert pulled == 0
    assert data_files(settings) == []


@pytest.mark.parametrize(
    "filename",
    [
        b"../../../../../../tmp/psotrack-evil.mp4",
        b"..\\..\\..\\windows\\evil.mp4",
        b"/etc/passwd",
        b"a\x00b/../../c.mp4",
        b"x" * 1000 + b".mp4",
        b"..",
        b"\xff\xfe\x01\x02.mp4",
    ],
)
def test_hostile_client_names_are_labels_only(
    client: TestClient, settings: Settings, clip: Path, tmp_path: Path, filename: bytes
) -> None:
    """The client's name is never a path: the file lands as data/videos/<video_id><ext> and the
    name kept is a short label without folders or control characters."""
    before = sorted(p for p in tmp_path.rglob("*") if p.is_file())
    body, headers = raw_multipart(filename, clip.read_bytes())
    response = client.post("/api/videos", content=body, headers=headers)
    assert response.status_code == 201, response.text
    video = response.json()
    name = video["name"]
    assert "/" not in name and "\\" not in name and "\x00" not in name and ".." not in name
    assert 0 < len(name) <= 200
    assert all(ord(c) >= 32 for c in name)
    assert data_files(settings) == [
        f"videos/{video['video_id']}" + (".mp4" if name.endswith(".mp4") else ".video")
    ]
    after = sorted(p for p in tmp_path.rglob("*") if p.is_file())
    assert [p for p in after if p not in before and settings.data_dir not in p.parents] == []
    assert not Path("/tmp/psotrack-evil.mp4").exists()
    assert client.get(f"/api/videos/{video['video_id']}/frames/0").status_code == 200


def test_hostile_name_on_a_non_video_leaves_nothing(client: TestClient, settings: Settings) -> None:
    body, headers = raw_multipart(b"../../x\x00.mp4", b"not a video at all" * 50)
    assert_error(
        client.post("/api/videos", content=body, headers=headers), 415, "not a decodable video"
    )
    assert data_files(settings) == []


def test_malformed_multipart_bodies_are_422(client: TestClient, settings: Settings) -> None:
    assert_error(
        client.post(
            "/api/videos", content=b"garbage", headers={"content-type": "multipart/form-data"}
        ),
        422,
        "multipart",
    )
    assert_error(
        client.post(
            "/api/videos",
            content=b"--nope\r\nbroken",
            headers={"content-type": "multipart/form-data; boundary=b"},
        ),
        422,
    )
    assert data_files(settings) == []


# Jobs ---------------------------------------------------------------------------------


def test_unknown_ids_are_404_naming_the_id(client: TestClient) -> None:
    ghost = "f" * 32
    for method, path in (
        ("get", f"/api/jobs/{ghost}"),
        ("delete", f"/api/jobs/{ghost}"),
        ("get", f"/api/jobs/{ghost}/results"),
        ("get", f"/api/jobs/{ghost}/results.mot"),
        ("post", f"/api/jobs/{ghost}/pause"),
        ("post", f"/api/jobs/{ghost}/step"),
        ("get", f"/api/videos/{ghost}"),
        ("delete", f"/api/videos/{ghost}"),
        ("get", f"/api/videos/{ghost}/frames/0"),
    ):
        assert_error(getattr(client, method)(path), 404, ghost)
    assert_error(client.patch(f"/api/jobs/{ghost}/params", json={"particles": 5}), 404, ghost)
    assert_error(client.put(f"/api/jobs/{ghost}/pace", json={"pace_fps": 5}), 404, ghost)
    assert_error(client.post("/api/jobs", json={"video_id": ghost}), 404, ghost)


def test_bad_job_parameters_name_the_parameter(client: TestClient) -> None:
    for params, words in (
        ({"particles": -3}, ["particles"]),
        ({"iterations": 10**9}, ["iterations"]),
        ({"inertia": None}, ["inertia"]),
        ({"seed": "abc"}, ["seed"]),
        ({"nonsense": 1}, ["nonsense"]),
    ):
        assert_error(
            client.post("/api/jobs", json={"sample": "mover", "params": params}), 422, *words
        )
    assert_error(
        client.post("/api/jobs", json={"sample": "mover", "init": [0, 0, -5, 10]}), 422, "init"
    )
    assert_error(
        client.post("/api/jobs", json={"sample": "mover", "init": ["a", 0, 5, 10]}), 422, "init"
    )
    assert client.get("/api/jobs").json() == []


def test_finished_jobs_refuse_cancel_and_retune(client: TestClient) -> None:
    job_id = client.post("/api/jobs", json={"sample": "mover"}).json()["job_id"]
    assert wait_job(client, job_id)["status"] == "done"
    before = client.get(f"/api/jobs/{job_id}/results").json()
    assert_error(client.delete(f"/api/jobs/{job_id}"), 409, job_id, "done")
    assert_error(
        client.patch(f"/api/jobs/{job_id}/params", json={"particles": 30}), 409, "retune", "done"
    )
    assert_error(client.post(f"/api/jobs/{job_id}/pause"), 409, "done")
    assert_error(client.put(f"/api/jobs/{job_id}/pace", json={"pace_fps": 3}), 409, "done")
    job = client.get(f"/api/jobs/{job_id}").json()
    assert job["status"] == "done" and job["params"]["particles"] != 30
    assert client.get(f"/api/jobs/{job_id}/results").json() == before


def _corrupt_second_half(path: Path) -> None:
    """Zero the second half of an mp4's media data: it still opens, but decoding stops early."""
    data = bytearray(path.read_bytes())
    mdat, moov = data.find(b"mdat"), data.find(b"moov")
    assert 0 < mdat < moov, "expected mp4v output with the index at the end"
    start = mdat + (moov - mdat) // 2
    data[start : moov - 8] = bytes(moov - 8 - start)
    path.write_bytes(bytes(data))


def test_video_corrupt_half_way_fails_the_job_and_keeps_the_frames_so_far(
    client: TestClient, settings: Settings, clip: Path, tmp_path: Path
) -> None:
    broken = tmp_path / "broken.mp4"
    shutil.copy(clip, broken)
    _corrupt_second_half(broken)
    decodable = count_frames(open_frames(broken))
    assert 0 < decodable < FRAMES and open_frames(broken).info.frames == FRAMES

    video = post_file(client, clip.read_bytes()).json()
    stored = settings.videos_dir / f"{video['video_id']}.mp4"
    shutil.copy(broken, stored)  # the disk copy goes bad after the upload was checked
    job_id = client.post("/api/jobs", json={"video_id": video["video_id"]}).json()["job_id"]
    job = wait_job(client, job_id)
    assert job["status"] == "failed", job
    assert f"after {decodable} of {FRAMES} frames" in job["error"], job["error"]
    assert str(settings.data_dir) not in job["error"]
    doc = client.get(f"/api/jobs/{job_id}/results").json()
    assert doc["complete"] is False and doc["frames_done"] == decodable
    assert [f["frame"] for f in doc["frames"]] == list(range(decodable))
    assert client.get(f"/api/jobs/{job_id}/results.mot").status_code == 200
    # The API and the other worker are fine.
    other = client.post("/api/jobs", json={"sample": "mover"}).json()["job_id"]
    assert wait_job(client, other)["status"] == "done"

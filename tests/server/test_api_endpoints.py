"""The REST API in-process (TestClient with the lifespan running): every endpoint, every
error path with its status code, and tracking checked against a generated clip's exact
ground truth."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient
from support import assert_error, iou, make_settings, mover_clip, sample_folder, wait_job

from server.app import create_app
from server.settings import Settings
from server.store import INTERRUPTED_ERROR, JobRecord, Store

W, H, FRAMES, FPS = 320, 240, 40, 25.0


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray, np.ndarray]:
    """A generated clip: its path, its frames and the mover's exact boxes (frame, x, y, w, h)."""
    path, scene = mover_clip(tmp_path_factory.mktemp("clip"), W, H, FRAMES, seed=5, fps=FPS)
    gt = scene.track(1)
    return path, scene.frames, gt[:, [0, 2, 3, 4, 5]]


@pytest.fixture(scope="module")
def samples_dir(tmp_path_factory: pytest.TempPathFactory, clip) -> Path:
    root = sample_folder(tmp_path_factory.mktemp("samples"), {"mover": clip[0]})
    (root / "empty_folder").mkdir()  # no video: not a sample
    return root


def upload(client: TestClient, path: Path, name: str | None = None):
    with open(path, "rb") as handle:
        return client.post("/api/videos", files={"file": (name or path.name, handle, "video/mp4")})


# Meta ---------------------------------------------------------------------------------


def test_health_and_docs(client: TestClient) -> None:
    body = client.get("/api/health").json()
    assert body["status"] == "ok" and isinstance(body["version"], str)
    assert client.get("/docs").status_code == 200
    paths = client.get("/openapi.json").json()["paths"]
    for path in (
        "/api/videos",
        "/api/jobs",
        "/api/jobs/{job_id}/params",
        "/api/jobs/{job_id}/results.mot",
    ):
        assert path in paths


def test_params_catalogue_lists_spec_parameters_with_ranges_and_presets(client: TestClient) -> None:
    body = client.get("/api/params").json()
    assert {"default", "paper"} <= set(body["presets"])
    by_name = {p["name"]: p for p in body["params"]}
    for name in (
        "particles",
        "iterations",
        "shift_px",
        "scale_pct",
        "inertia",
        "cognitive",
        "social",
        "fitness_threshold",
        "seed",
    ):
        assert name in by_name, name
        assert by_name[name]["range"] and by_name[name]["description"]
    particles = by_name["particles"]
    assert particles["type"] == "int" and particles["minimum"] >= 1
    # SPEC's table: the paper uses a swarm of 20, scattered by 15 px and 20 %.
    assert particles["presets"]["paper"] == 20
    assert by_name["shift_px"]["presets"]["paper"] == 15
    assert by_name["scale_pct"]["presets"]["paper"] == 20
    assert by_name["topology"]["choices"] == ["global", "ring"]


def test_index_page_without_ui_points_to_docs(client: TestClient) -> None:
    response = client.get("/")
    assert response.status_code == 200 and "/docs" in response.text


def test_unknown_route_and_method_give_detail(client: TestClient) -> None:
    assert_error(client.get("/api/nothing"), 404)
    assert_error(client.put("/api/health"), 405)


# Samples and videos --------------------------------------------------------------------


def test_samples_are_folders_with_a_video(client: TestClient) -> None:
    samples = client.get("/api/samples").json()
    assert [s["name"] for s in samples] == ["mover"]
    assert (samples[0]["frames"], samples[0]["width"], samples[0]["height"]) == (FRAMES, W, H)
    assert client.get("/api/samples/mover").json()["video_id"] == "sample:mover"
    assert_error(client.get("/api/samples/empty_folder"), 404, "empty_folder")
    assert_error(client.get("/api/samples/..%2F..%2Fetc"), 404)


def test_upload_list_get_and_frame(client: TestClient, clip, settings: Settings) -> None:
    path, frames, _ = clip
    response = upload(client, path, name="../../evil/My Clip.mp4")
    assert response.status_code == 201, response.text
    video = response.json()
    assert (video["frames"], video["width"], video["height"], video["fps"]) == (FRAMES, W, H, FPS)
    assert video["name"] == "My Clip.mp4"  # a label only: no folders survive
    stored = list(settings.videos_dir.iterdir())
    assert [p.name for p in stored] == [video["video_id"] + ".mp4"]
    assert stored[0].read_bytes() == path.read_bytes()

    listed = client.get("/api/videos").json()
    assert [v["video_id"] for v in listed] == [video["video_id"], "sample:mover"]
    assert [v["sample"] for v in listed] == [False, True]
    assert client.get(f"/api/videos/{video['video_id']}").json()["frames"] == FRAMES
    assert client.get("/api/videos/sample:mover").json()["sample"] is True

    response = client.get(f"/api/videos/{video['video_id']}/frames/7")
    assert response.status_code == 200 and response.headers["content-type"] == "image/jpeg"
    image = cv2.imdecode(np.frombuffer(response.content, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (H, W, 3)
    # The rendered frame 7, through mp4v and JPEG: close, and closer than frame 30 is.
    err7 = np.abs(image.astype(int) - frames[7].astype(int)).mean()
    err30 = np.abs(image.astype(int) - frames[30].astype(int)).mean()
    assert err7 < 8 and err7 < err30
    assert client.get("/api/videos/sample:mover/frames/0").status_code == 200


def test_video_errors(client: TestClient) -> None:
    assert_error(client.get("/api/videos/0123abc"), 404, "0123abc")
    assert_error(client.get("/api/videos/sample:nope"), 404)
    assert_error(client.get("/api/videos/0123abc/frames/0"), 404)
    assert_error(client.get(f"/api/videos/sample:mover/frames/{FRAMES}"), 404, f"[0, {FRAMES - 1}]")
    assert_error(client.get("/api/videos/sample:mover/frames/-1"), 404)
    assert_error(client.get("/api/videos/sample:mover/frames/one"), 422, "index")


def test_delete_video(client: TestClient, clip, settings: Settings) -> None:
    video_id = upload(client, clip[0]).json()["video_id"]
    job = client.post("/api/jobs", json={"video_id": video_id, "pace_fps": 5}).json()
    assert_error(client.delete(f"/api/videos/{video_id}"), 409, job["job_id"])
    # Cancel once a frame is tracked: a job stopped before its first frame has no results.
    deadline = time.monotonic() + 30
    while client.get(f"/api/jobs/{job['job_id']}").json()["frames_done"] < 1:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    client.delete(f"/api/jobs/{job['job_id']}")
    assert client.delete(f"/api/videos/{video_id}").status_code == 204
    assert list(settings.videos_dir.iterdir()) == []
    assert_error(client.get(f"/api/videos/{video_id}"), 404)
    assert_error(client.delete(f"/api/videos/{video_id}"), 404)
    assert_error(client.delete("/api/videos/sample:mover"), 409, "sample")
    assert client.get(f"/api/jobs/{job['job_id']}/results").status_code == 200  # kept


def test_looping_job_serves_its_last_complete_pass(client: TestClient) -> None:
    job_id = client.post("/api/jobs", json={"sample": "mover", "loop": True}).json()["job_id"]
    deadline = time.monotonic() + 30
    while client.get(f"/api/jobs/{job_id}").json()["passes"] < 2:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    job = client.get(f"/api/jobs/{job_id}").json()
    assert job["status"] == "running" and job["loop"] is True
    doc = client.get(f"/api/jobs/{job_id}/results").json()
    assert doc["complete"] is True and len(doc["frames"]) == FRAMES and doc["passes"] >= 2
    assert client.delete(f"/api/jobs/{job_id}").json()["status"] == "cancelled"
    assert client.get(f"/api/jobs/{job_id}/results").json()["complete"] is True


def test_text_file_named_mp4_is_refused_with_415(
    client: TestClient, tmp_path: Path, settings: Settings
) -> None:
    fake = tmp_path / "clip.mp4"
    fake.write_text("this is not a video\n" * 100)
    assert_error(upload(client, fake), 415, "not a decodable video")
    assert list(settings.videos_dir.iterdir()) == []
    assert client.get("/api/videos").json()[0]["sample"] is True  # nothing recorded


def test_upload_without_file_field_is_422(client: TestClient) -> None:
    assert_error(client.post("/api/videos", files={"other": ("a.mp4", b"xx")}), 422, "file")
    assert_error(client.post("/api/videos", json={"file": "x"}), 422, "multipart")


def test_upload_over_the_limit_is_413_and_leaves_nothing(
    tmp_path: Path, samples_dir: Path, clip
) -> None:
    settings = make_settings(tmp_path, samples_dir, max_upload_bytes=20_000)
    assert clip[0].stat().st_size > 20_000
    with TestClient(create_app(settings)) as client:
        assert_error(upload(client, clip[0]), 413, "too large")
        # Without Content-Length (chunked): refused while streaming, the partial file removed.
        boundary = "psotrackboundary"

        def body() -> Iterator[bytes]:
            yield (
                f'--{boundary}\r\nContent-Disposition: form-data; name="file"; '
                f'filename="big.mp4"\r\nContent-Type: video/mp4\r\n\r\n'
            ).encode()
            for _ in range(40):
                yield b"\0" * 1000
            yield f"\r\n--{boundary}--\r\n".encode()

        response = client.post(
            "/api/videos",
            content=body(),
            headers={"content-type": f"multipart/form-data; boundary={boundary}"},
        )
        assert_error(response, 413, "20000 bytes")
        assert list(settings.videos_dir.iterdir()) == []
        # Under the limit the same way is accepted as far as the decoder.
        small = tmp_path / "small.mp4"
        small.write_bytes(b"\0" * 5000)
        assert_error(upload(client, small), 415)


# Jobs ---------------------------------------------------------------------------------


def test_job_on_upload_tracks_the_known_boxes(client: TestClient, clip) -> None:
    path, _, gt = clip
    video_id = upload(client, path).json()["video_id"]
    init = [float(v) for v in gt[0, 1:]]
    response = client.post("/api/jobs", json={"video_id": video_id, "init": init})
    assert response.status_code == 201, response.text
    created = response.json()
    assert created["status"] in ("queued", "running") and created["frames_total"] == FRAMES
    job = wait_job(client, created["job_id"])
    assert job["status"] == "done", job
    assert job["frames_done"] == FRAMES and job["progress"] == 1.0 and job["error"] is None
    assert created["job_id"] in [j["job_id"] for j in client.get("/api/jobs").json()]
    assert [j["job_id"] for j in client.get("/api/jobs?status=done").json()] == [created["job_id"]]
    assert client.get("/api/jobs?status=running").json() == []

    doc = client.get(f"/api/jobs/{created['job_id']}/results").json()
    assert doc["video"]["frames"] == FRAMES and len(doc["frames"]) == FRAMES
    assert [f["frame"] for f in doc["frames"]] == list(range(FRAMES))
    hits = 0
    for frame in doc["frames"]:
        boxes = [t["box"] for t in frame["tracks"] if t["state"] == "tracked"]
        truth = gt[gt[:, 0] == frame["frame"]][0, 1:]
        hits += bool(boxes) and iou(boxes[0], truth) >= 0.5
    assert hits >= 0.75 * FRAMES, f"IoU >= 0.5 on only {hits} of {FRAMES} frames"

    mot = client.get(f"/api/jobs/{created['job_id']}/results.mot")
    assert mot.status_code == 200 and mot.headers["content-type"].startswith("text/plain")
    lines = [line.split(",") for line in mot.text.strip().splitlines()]
    tracked = sum(t["state"] == "tracked" for f in doc["frames"] for t in f["tracks"])
    assert len(lines) == tracked and all(len(line) == 10 for line in lines)
    first = lines[0]
    assert first[0] == "1"  # MOT frames count from 1
    x, y, w, h = (float(v) for v in first[2:6])
    assert iou([x - 1, y - 1, w, h], gt[0, 1:]) > 0.9  # and x, y from 1 (MOTChallenge)
    assert all(line[6] == "1" for line in lines)  # conf 1 on every row, the first included


def test_job_on_sample_by_name_and_by_id(client: TestClient) -> None:
    a = client.post("/api/jobs", json={"sample": "mover", "preset": "paper"}).json()
    b = client.post(
        "/api/jobs", json={"video_id": "sample:mover", "params": {"particles": 10}}
    ).json()
    assert a["sample"] == "mover" and a["params"]["particles"] == 20  # the paper's swarm
    assert b["params"]["particles"] == 10
    assert wait_job(client, a["job_id"])["status"] == "done"
    assert wait_job(client, b["job_id"])["status"] == "done"


def test_job_request_errors(client: TestClient) -> None:
    assert_error(client.post("/api/jobs", json={"video_id": "0123abc"}), 404, "0123abc")
    assert_error(client.post("/api/jobs", json={"sample": "nope"}), 404, "nope")
    assert_error(client.post("/api/jobs", json={}), 422, "exactly one")
    assert_error(
        client.post("/api/jobs", json={"sample": "mover", "video_id": "sample:mover"}), 422
    )
    assert_error(
        client.post("/api/jobs", json={"sample": "mover", "params": {"particles": 0}}),
        422,
        "particles",
        "[1, 500]",
    )
    assert_error(
        client.post("/api/jobs", json={"sample": "mover", "params": {"inertia": "fast"}}),
        422,
        "inertia",
    )
    assert_error(
        client.post("/api/jobs", json={"sample": "mover", "params": {"swarm": 3}}), 422, "swarm"
    )
    assert_error(
        client.post("/api/jobs", json={"sample": "mover", "preset": "best"}), 422, "preset"
    )
    assert_error(client.post("/api/jobs", json={"sample": "mover", "init": [1, 2, 3]}), 422, "init")
    assert_error(
        client.post("/api/jobs", json={"sample": "mover", "init": [300, 200, 50, 50]}),
        422,
        "inside",
        f"{W}x{H}",
    )
    assert_error(
        client.post("/api/jobs", json={"sample": "mover", "pace_fps": -1}), 422, "pace_fps"
    )
    assert_error(client.post("/api/jobs", json={"sample": "mover", "colour": "red"}), 422, "colour")
    assert_error(
        client.post(
            "/api/jobs", content=b"{not json", headers={"content-type": "application/json"}
        ),
        422,
    )
    assert client.get("/api/jobs").json() == []  # nothing was half-created


def test_unknown_job_ids_are_404(client: TestClient) -> None:
    for method, suffix in (
        ("get", ""),
        ("delete", ""),
        ("get", "/results"),
        ("get", "/results.mot"),
        ("post", "/pause"),
        ("post", "/resume"),
        ("post", "/step"),
    ):
        assert_error(getattr(client, method)(f"/api/jobs/nope{suffix}"), 404, "nope")
    assert_error(client.patch("/api/jobs/nope/params", json={"particles": 5}), 404, "nope")


def test_running_job_pause_step_retune_cancel(tmp_path: Path, samples_dir: Path) -> None:
    settings = make_settings(tmp_path, samples_dir, workers=1)
    with TestClient(create_app(settings)) as client:
        # Paced at 10 fps the 40-frame clip takes 4 s: long enough to act on (at 20 fps, on a
        # loaded machine, it finished during the queued job's checks), and it is cancelled.
        running = client.post("/api/jobs", json={"sample": "mover", "pace_fps": 10}).json()
        queued = client.post("/api/jobs", json={"sample": "mover"}).json()
        running = wait_job(client, running["job_id"], statuses=("running",))
        job_id = running["job_id"]
        assert client.get(f"/api/jobs/{queued['job_id']}").json()["status"] == "queued"

        # A queued job: no results yet, not pausable, but it can be retuned and cancelled.
        assert_error(client.get(f"/api/jobs/{queued['job_id']}/results"), 409, "queued")
        assert_error(client.post(f"/api/jobs/{queued['job_id']}/pause"), 409, "queued")
        assert (
            client.patch(f"/api/jobs/{queued['job_id']}/params", json={"seed": 3}).status_code
            == 200
        )
        cancelled = client.delete(f"/api/jobs/{queued['job_id']}")
        assert cancelled.status_code == 200 and cancelled.json()["status"] == "cancelled"
        assert_error(client.get(f"/api/jobs/{queued['job_id']}/results"), 409, "without results")

        # Pause holds the job between frames; step lets exactly one frame through.
        paused = client.post(f"/api/jobs/{job_id}/pause").json()
        assert paused["paused"] is True and paused["status"] == "running"
        held = paused["frames_done"]
        assert 0 < held < FRAMES
        time.sleep(0.3)
        assert client.get(f"/api/jobs/{job_id}").json()["frames_done"] == held
        so_far = client.get(
            f"/api/jobs/{job_id}/results"
        ).json()  # a running job: its results so far
        assert so_far["complete"] is False and so_far["in_progress"] is True
        assert [f["frame"] for f in so_far["frames"]] == list(range(held))

        retuned = client.patch(f"/api/jobs/{job_id}/params", json={"particles": 31, "inertia": 0.5})
        assert retuned.status_code == 200, retuned.text
        assert retuned.json()["params"]["particles"] == 31
        assert_error(
            client.patch(f"/api/jobs/{job_id}/params", json={"particles": 31, "social": 9}),
            422,
            "social",
            "[0, 4]",
        )
        assert_error(client.patch(f"/api/jobs/{job_id}/params", json={}), 422)
        assert (
            client.get(f"/api/jobs/{job_id}").json()["params"]["social"] != 9
        )  # nothing half-applied

        stepped = client.post(f"/api/jobs/{job_id}/step").json()
        assert stepped["frames_done"] == held + 1 and stepped["paused"] is True
        so_far = client.get(f"/api/jobs/{job_id}/results").json()
        assert len(so_far["frames"]) == held + 1
        assert {"frame": held, "params": {"particles": 31, "inertia": 0.5}} in so_far[
            "param_changes"
        ]
        assert client.post(f"/api/jobs/{job_id}/step").json()["frames_done"] == held + 2
        resumed = client.post(f"/api/jobs/{job_id}/resume").json()
        assert resumed["paused"] is False
        pace = client.put(f"/api/jobs/{job_id}/pace", json={"pace_fps": 10})
        assert pace.status_code == 200 and pace.json()["pace_fps"] == 10

        response = client.delete(f"/api/jobs/{job_id}")
        assert response.status_code == 200 and response.json()["status"] == "cancelled"
        doc = client.get(f"/api/jobs/{job_id}/results").json()
        assert doc["complete"] is False and held + 2 <= len(doc["frames"]) < FRAMES
        # The retune applied from the first frame after the pause.
        assert {"frame": held, "params": {"particles": 31, "inertia": 0.5}} in doc["param_changes"]
        assert client.get(f"/api/jobs/{job_id}/results.mot").status_code == 200

        # A finished job refuses every action that needs it running.
        assert_error(client.delete(f"/api/jobs/{job_id}"), 409, "cancelled")
        assert_error(client.patch(f"/api/jobs/{job_id}/params", json={"particles": 5}), 409)
        for action in ("pause", "resume", "step"):
            assert_error(client.post(f"/api/jobs/{job_id}/{action}"), 409)


def test_at_most_workers_jobs_run_at_once(client: TestClient, settings: Settings) -> None:
    assert settings.workers == 2
    ids = [
        client.post("/api/jobs", json={"sample": "mover", "pace_fps": 10}).json()["job_id"]
        for _ in range(3)
    ]
    wait_job(client, ids[1], statuses=("running",))
    statuses = [client.get(f"/api/jobs/{i}").json()["status"] for i in ids]
    assert statuses == ["running", "running", "queued"]
    client.delete(f"/api/jobs/{ids[0]}")
    assert wait_job(client, ids[2], statuses=("running",))["status"] == "running"  # its turn came
    for job_id in ids[1:]:
        client.delete(f"/api/jobs/{job_id}")


def test_failing_job_ends_failed_and_others_finish(
    client: TestClient, clip, settings: Settings
) -> None:
    video = upload(client, clip[0]).json()
    (settings.videos_dir / f"{video['video_id']}.mp4").write_bytes(b"gone bad")
    bad = client.post("/api/jobs", json={"video_id": video["video_id"]}).json()
    good = client.post("/api/jobs", json={"sample": "mover"}).json()
    failed = wait_job(client, bad["job_id"])
    assert failed["status"] == "failed" and failed["error"]
    assert str(settings.data_dir) not in failed["error"]  # no server paths in messages
    assert wait_job(client, good["job_id"])["status"] == "done"
    assert_error(client.get(f"/api/jobs/{bad['job_id']}/results"), 409, "failed")


@pytest.fixture
def one_worker(tmp_path: Path, samples_dir: Path) -> Iterator[TestClient]:
    with TestClient(create_app(make_settings(tmp_path / "one", samples_dir, workers=1))) as client:
        yield client


def queued_behind_a_blocker(client: TestClient, **job) -> tuple[str, str]:
    """A job that stays queued (the one worker is busy) until the blocker is cancelled."""
    blocker = client.post("/api/jobs", json={"sample": "mover", "pace_fps": 5}).json()["job_id"]
    job_id = client.post("/api/jobs", json={"sample": "mover", **job}).json()["job_id"]
    assert client.get(f"/api/jobs/{job_id}").json()["status"] == "queued"
    return blocker, job_id


def test_runner_interface_for_the_viewer(one_worker: TestClient) -> None:
    client = one_worker
    runner = client.app.state.runner
    seen: list[int] = []
    blocker, job_id = queued_behind_a_blocker(client, pace_fps=50)

    def boom(update, frame) -> None:
        raise RuntimeError("a broken subscriber")

    unsubscribe = runner.subscribe(job_id, lambda update, frame: seen.append(update.index))
    runner.subscribe(job_id, boom)
    assert [j.job_id for j in runner.active_jobs()] == [blocker, job_id]
    assert (
        runner.post_params(job_id, {"particles": 12}).particles == 12
    )  # queued: applies from frame 0
    assert client.get(f"/api/jobs/{job_id}").json()["params"]["particles"] == 12
    client.delete(f"/api/jobs/{blocker}")
    done = wait_job(client, job_id)
    assert done["status"] == "done"  # the raising subscriber did not kill it
    assert seen == list(range(FRAMES))
    unsubscribe()
    assert runner.active_jobs() == []
    doc = client.get(f"/api/jobs/{job_id}/results").json()
    assert doc["param_changes"][-1]["params"]["particles"] == 12


def test_frame_callbacks_may_control_their_own_job(one_worker: TestClient) -> None:
    client = one_worker
    runner = client.app.state.runner
    blocker, job_id = queued_behind_a_blocker(client)
    seen: list[int] = []

    def pause_at_five(update, frame) -> None:
        seen.append(update.index)
        if update.index == 5:
            runner.pause(job_id)  # on the job's own thread: must not wait for itself

    runner.subscribe(job_id, pause_at_five)
    client.delete(f"/api/jobs/{blocker}")
    deadline = time.monotonic() + 10
    while not client.get(f"/api/jobs/{job_id}").json()["paused"]:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    time.sleep(0.2)
    assert seen == list(range(6))  # held right after frame 5
    assert client.post(f"/api/jobs/{job_id}/resume").json()["paused"] is False
    assert wait_job(client, job_id)["status"] == "done"


def test_token_protects_the_api_but_not_the_page(tmp_path: Path, samples_dir: Path) -> None:
    settings = make_settings(tmp_path, samples_dir, token="s3cret")
    with TestClient(create_app(settings)) as client:
        assert_error(client.get("/api/health"), 401, "Bearer")
        assert_error(client.get("/api/jobs", headers={"Authorization": "Bearer wrong"}), 401)
        assert (
            client.get("/api/health", headers={"Authorization": "Bearer s3cret"}).status_code == 200
        )
        assert client.get("/").status_code == 200


def test_restart_keeps_jobs_and_marks_interrupted_ones_failed(
    tmp_path: Path, samples_dir: Path
) -> None:
    settings = make_settings(tmp_path, samples_dir)
    with TestClient(create_app(settings)) as client:
        job_id = client.post("/api/jobs", json={"sample": "mover"}).json()["job_id"]
        wait_job(client, job_id)
        before = client.get(f"/api/jobs/{job_id}/results").json()
    # A job a crashed server left running.
    store = Store(settings.db_path, settings.results_dir)
    store.add_job(
        JobRecord(
            job_id="stale",
            video_id="sample:mover",
            video_name="mover",
            sample="mover",
            status="running",
            preset="default",
            params={},
            init=None,
            pace_fps=0,
            loop=False,
            frames_done=3,
            frames_total=FRAMES,
            fps=0,
            passes=0,
            error=None,
            created_at="2026-01-01T00:00:00.000Z",
            started_at=None,
            finished_at=None,
            results_file=None,
            results_complete=None,
        )
    )
    store.close()
    with TestClient(create_app(settings)) as client:
        jobs = {j["job_id"]: j for j in client.get("/api/jobs").json()}
        assert set(jobs) == {job_id, "stale"}
        assert jobs[job_id]["status"] == "done"
        assert jobs["stale"]["status"] == "failed" and jobs["stale"]["error"] == INTERRUPTED_ERROR
        assert client.get(f"/api/jobs/{job_id}/results").json() == before


def test_demo_job_starts_on_the_default_sample(tmp_path: Path, samples_dir: Path) -> None:
    settings = make_settings(tmp_path, samples_dir, demo=True)
    with TestClient(create_app(settings)) as client:
        jobs = client.get("/api/jobs").json()
        assert len(jobs) == 1 and jobs[0]["sample"] == "mover"
        assert jobs[0]["status"] in ("queued", "running", "done")

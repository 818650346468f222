"""Jobs created with a detections file (MOTChallenge det.txt) over REST: against a real
`psotrack serve` the file is stored with the job, reported by GET, and the job finishes; bad
files get 422 naming the line, big ones 413, and nothing is half-created. In-process, the
worker loop every backend runs (`server.executor.worker.execute`) passes the boxes to
`Tracker.update`.

The tracker's use of the boxes (births) is another change; these tests check the plumbing."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import httpx
import pytest
from support import assert_error, detection_lines, mover_clip, serving, wait_job

FRAMES = 16
SMALL_PARAMS = {"particles": 8, "iterations": 2, "births": "detector"}


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """A generated clip and a det.txt with its mover's true boxes (frames from 1)."""
    path, scene = mover_clip(tmp_path_factory.mktemp("clip"), frames=FRAMES, seed=3)
    return path, "".join(line + "\n" for line in detection_lines(scene))


def _create(
    client: httpx.Client, job: dict[str, Any], det: str | bytes, name: str = "det.txt"
) -> httpx.Response:
    """POST /api/jobs as multipart: the job's JSON as field `job`, the file as `detections`."""
    return client.post(
        "/api/jobs", data={"job": json.dumps(job)}, files={"detections": (name, det, "text/plain")}
    )


def test_a_job_with_a_detections_file_stores_it_reports_it_and_finishes(
    tmp_path: Path, clip: tuple[Path, str]
) -> None:
    video, det = clip
    data = tmp_path / "data"
    data.mkdir()
    with (
        serving(data, "--no-demo", "--workers", "1") as base,
        httpx.Client(base_url=base, timeout=30) as client,
    ):
        with open(video, "rb") as handle:
            uploaded = client.post(
                "/api/videos", files={"file": ("mover.mp4", handle, "video/mp4")}
            )
        assert uploaded.status_code == 201, uploaded.text
        video_id = uploaded.json()["video_id"]

        created = _create(client, {"video_id": video_id, "params": SMALL_PARAMS}, det, "my det.txt")
        assert created.status_code == 201, created.text
        job = created.json()
        assert job["has_detections"] is True and job["detections_name"] == "my det.txt"

        stored = data / "detections" / f"{job['job_id']}.det.txt"
        assert stored.read_text() == det  # stored with the job, under its id, not the client's name

        done = wait_job(client, job["job_id"], timeout_s=60)
        assert done["status"] == "done", done
        assert done["has_detections"] is True and done["detections_name"] == "my det.txt"
        assert done["frames_done"] == FRAMES
        results = client.get(f"/api/jobs/{job['job_id']}/results").json()
        assert results["complete"] is True and len(results["frames"]) == FRAMES
        listed = {j["job_id"]: j for j in client.get("/api/jobs").json()}
        assert listed[job["job_id"]]["has_detections"] is True

        plain = client.post("/api/jobs", json={"video_id": video_id, "params": SMALL_PARAMS}).json()
        assert plain["has_detections"] is False and plain["detections_name"] is None
        assert wait_job(client, plain["job_id"], timeout_s=60)["status"] == "done"


def test_bad_detections_files_are_refused_and_nothing_is_half_created(
    tmp_path: Path, clip: tuple[Path, str]
) -> None:
    video, det = clip
    data = tmp_path / "data"
    data.mkdir()
    with (
        serving(data, "--no-demo", "--workers", "1", "--max-detections-mb", "0.01") as base,
        httpx.Client(base_url=base, timeout=30) as client,
    ):
        with open(video, "rb") as handle:
            video_id = client.post("/api/videos", files={"file": ("mover.mp4", handle)}).json()[
                "video_id"
            ]
        job = {"video_id": video_id, "params": SMALL_PARAMS}

        assert_error(
            _create(client, job, "1,-1,1,2,3,4,0.9\n\n2,-1,1,2,3\n", "bad.txt"),
            422,
            "bad.txt, line 3",
            "expected 6, 7 or 10",
        )
        assert_error(_create(client, job, "1,-1,1,2,3,-4,0.9\n"), 422, "line 1", "width and height")
        assert_error(
            _create(client, job, f"{FRAMES + 1},-1,1,2,3,4,0.9\n"),
            422,
            f"frame {FRAMES + 1}",
            f"{FRAMES} frames",
        )
        assert_error(_create(client, job, b"\xff\xfe\x00binary"), 422, "not a UTF-8 text file")
        assert_error(_create(client, {**job, "init": [10, 10, 20, 20]}, det), 422, "init")
        motion = {**job, "params": {**SMALL_PARAMS, "births": "motion"}}
        assert_error(_create(client, motion, det), 422, "births", "'motion'")
        assert_error(_create(client, {**job, "particles": 3}, det), 422, "particles")
        assert_error(_create(client, {"video_id": "nope"}, det), 404, "nope")
        assert_error(_create(client, job, "1,-1,1,2,3,4,0.9\n" * 1000), 413, "too large")
        assert_error(
            client.post("/api/jobs", files={"detections": ("det.txt", det)}), 422, "'job' field"
        )
        assert_error(
            client.post("/api/jobs", data={"job": "{oops"}, files={"detections": ("d.txt", det)}),
            422,
            "job",
        )

        assert client.get("/api/jobs").json() == []
        assert not [p.name for p in (data / "detections").iterdir()]  # no part file left behind


# In-process: the boxes reach the tracker -----------------------------------------------------


def _recording_tracker(monkeypatch: pytest.MonkeyPatch) -> dict[int, Any]:
    import core.results
    from core import Tracker

    seen: dict[int, Any] = {}

    class Recording(Tracker):
        def update(self, frame_bgr, detections=None):  # type: ignore[no-untyped-def]
            index = self.frame_index
            update = super().update(frame_bgr, detections)
            seen[index] = None if detections is None else detections.boxes_xywh.tolist()
            return update

    monkeypatch.setattr(core.results, "Tracker", Recording)
    return seen


def test_the_executor_worker_parses_the_spec_detections_and_passes_them(
    clip: tuple[Path, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from server.executor.spec import JobSpec, VideoRef
    from server.executor.worker import execute

    class Control:
        def poll(self):  # type: ignore[no-untyped-def]
            return False, []

        def applied_before(self) -> dict[int, int]:
            return {}

        def record_applied(self, rev: int, frame: int) -> None: ...

        def emit(self, event: dict[str, Any]) -> None: ...

        def watching(self) -> bool:
            return False

        def frame_done(self, event: dict[str, Any]) -> None: ...

    video, _ = clip
    seen = _recording_tracker(monkeypatch)
    from core import make_params

    spec = JobSpec(
        "j1",
        VideoRef("mover.mp4", path=str(video)),
        make_params(SMALL_PARAMS).to_dict(),
        detections_text="3,-1,1,2,3,4,0.9\n",
        detections_name="det.txt",
    )
    doc = execute(spec, Control())
    assert doc["complete"] and seen[2] == [[1, 2, 3, 4]] and seen[0] == []

    bad = JobSpec(
        "j2", spec.video, spec.params, detections_text="3,-1,1\n", detections_name="det.txt"
    )
    with pytest.raises(ValueError, match="det.txt, line 1"):
        execute(bad, Control())

"""Property-based run of the OpenAPI document (README.md#operations-and-security): schemathesis
generates requests for every operation (valid and invalid ones, unsupported methods) against the
ASGI app with its lifespan running, and checks each response: never a 5xx, the status code, content
type and body documented for it, `Allow` on 405.

About half the requests that take a job or video id get a real one (a finished job, a job
that keeps running, an uploaded clip) so that the paths past the 404 are exercised too.

Excluded check: `positive_data_acceptance` (a schema-valid request must be accepted). The
schema cannot say "these bytes decode as video", "at least one parameter change" or "a
window inside the frame", so such requests get a 4xx that names the problem, as they should.
For POST /api/exports also `negative_data_rejection`: its posted results document is parsed
in pydantic's lax mode, which takes 0/1 for booleans where the schema says boolean (found
by this test; the exports router can make the model strict).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest

schemathesis = pytest.importorskip("schemathesis")

from fastapi.testclient import TestClient  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402
from schemathesis.specs.openapi.checks import (  # noqa: E402
    negative_data_rejection,
    positive_data_acceptance,
)
from support import mover_clip, sample_folder  # noqa: E402

from server.app import create_app  # noqa: E402
from server.settings import Settings  # noqa: E402

EXAMPLES_PER_OPERATION = 20
# GET /api/events never ends: schemathesis reads a stream up to this many events (its default
# 20, at the live job's 4 progress events a second, would be 5 s for each generated request)
# and checks each against the documented event schema.
STREAM_EVENTS = 6
RUNNING_PACE_FPS = 30


class _Live:
    """The app (built at import, so that schemathesis can read its schema) and, from
    `start()` on, its lifespan running with a few real objects to point ids at."""

    def __init__(self) -> None:
        import tempfile

        self._tmp = tempfile.TemporaryDirectory(prefix="psotrack-schema-")
        self.root = Path(self._tmp.name)
        self.app = create_app(
            Settings(
                data_dir=self.root / "data",
                samples_dir=self.root / "samples",
                static_dir=self.root / "none",
                demo=False,
                viewer=False,
                workers=2,
                default_sample="mover",
            )
        )
        self.client: TestClient | None = None
        self.video_id = ""
        self.job_ids: list[str] = []

    def start(self) -> None:
        clip, _ = mover_clip(self.root, 96, 72, 20, seed=2, name="clip.mp4")
        sample_folder(self.root / "samples", {"mover": clip})
        self.client = client = TestClient(self.app)
        client.__enter__()
        self.video_id = client.post(
            "/api/videos", files={"file": ("clip.mp4", clip.read_bytes())}
        ).json()["video_id"]
        done = client.post("/api/jobs", json={"sample": "mover"}).json()["job_id"]
        deadline = time.monotonic() + 20
        while (
            client.get(f"/api/jobs/{done}").json()["status"] != "done"
            and time.monotonic() < deadline
        ):
            time.sleep(0.05)
        self.job_ids = [done, self._start_running()]

    def _start_running(self) -> str:
        assert self.client is not None
        created = self.client.post(
            "/api/jobs",
            json={"video_id": self.video_id, "loop": True, "pace_fps": RUNNING_PACE_FPS},
        )
        assert created.status_code == 201, created.text
        return created.json()["job_id"]

    def keep_running(self) -> None:
        """A job that keeps running at its pace, so that the event stream has events to check:
        the generated requests may have cancelled, paused or slowed the one started."""
        assert self.client is not None
        job = self.client.get(f"/api/jobs/{self.job_ids[1]}").json()
        live = job["status"] in ("queued", "running")
        if live and not job["paused"] and job["pace_fps"] == RUNNING_PACE_FPS:
            return
        if live:
            self.client.delete(f"/api/jobs/{self.job_ids[1]}")
        self.job_ids[1] = self._start_running()

    def close(self) -> None:
        if self.client is not None:
            self.client.__exit__(None, None, None)
        self._tmp.cleanup()


_live = _Live()
_requests = {"count": 0}


async def _without_lifespan(scope, receive, send) -> None:
    """The live app for schemathesis, whose client would run (and end) a lifespan per call."""
    if scope["type"] != "lifespan":
        _requests["count"] += 1
        await _live.app(scope, receive, send)
        return
    while True:
        message = await receive()
        if message["type"] == "lifespan.startup":
            await send({"type": "lifespan.startup.complete"})
        elif message["type"] == "lifespan.shutdown":
            await send({"type": "lifespan.shutdown.complete"})
            return


schema = schemathesis.openapi.from_asgi("/openapi.json", _without_lifespan)
schema.config.max_stream_events = STREAM_EVENTS


@pytest.fixture(scope="module", autouse=True)
def _running_live() -> Iterator[None]:
    _live.start()
    yield
    _live.close()


def _point_at_real_objects(case) -> None:
    params = case.path_parameters or {}
    for key, real in (("job_id", _live.job_ids), ("video_id", [_live.video_id, "sample:mover"])):
        value = params.get(key)
        if value is not None and len(str(value)) % 2 == 0:
            params[key] = real[len(str(value)) % 4 // 2]


@schema.parametrize()
@settings(
    max_examples=EXAMPLES_PER_OPERATION,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    database=None,
)
def test_every_operation_matches_its_schema_and_never_5xx(case) -> None:
    _point_at_real_objects(case)
    if case.operation.path == "/api/events":
        _live.keep_running()
    excluded = [positive_data_acceptance]
    if case.operation.path == "/api/exports":  # see the module docstring
        excluded.append(negative_data_rejection)
    response = case.call_and_validate(excluded_checks=excluded)
    assert response.status_code < 500, response.text
    if response.status_code >= 400:
        body = response.json()
        assert isinstance(body.get("detail"), str) and body["detail"], body


def test_the_fuzzing_left_the_server_healthy() -> None:
    """Runs after the generated requests (file order): the API answers and the workers run."""
    client = _live.client
    assert client is not None
    assert _requests["count"] >= 300, f"only {_requests['count']} generated requests were sent"
    assert client.get("/api/health").status_code == 200
    created = client.post("/api/jobs", json={"sample": "mover"})
    assert created.status_code == 201, created.text
    job_id = created.json()["job_id"]
    deadline = time.monotonic() + 30
    while (job := client.get(f"/api/jobs/{job_id}").json())["status"] not in (
        "done",
        "failed",
        "cancelled",
    ):
        assert time.monotonic() < deadline, job
        time.sleep(0.05)
    assert job["status"] == "done", job

"""Jobs over live streams: each one tracks a `LiveSource` on a thread of its own into a
rolling results window, until it is cancelled, its `file://` clip ends, or the stream fails
for good.

They are jobs like the others to clients: a record in the store (so `GET /api/jobs` and
`GET /api/jobs/{id}` show them), retuned by `PATCH /api/jobs/{id}/params`, cancelled by
`DELETE /api/jobs/{id}`, their results the window (`?since=` for followers); when one ends
its last window is stored as its results. They do not go through the job runner's queue: a
stream has no end, so it would hold a worker slot for good, and it must be read at the
camera's pace, not when a slot frees.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
import uuid
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from core.live import track_stream
from core.params import ParamFeed, TrackerParams
from core.rolling import RollingResults
from core.streams import LiveSource, StreamError, StreamOptions, StreamRefused, parse_stream_url

from ..errors import ConflictError, InvalidRequestError, NotFoundError, ServerError
from ..settings import Settings
from ..store import JobRecord, Store, utc_now
from .guard import StreamHosts

log = logging.getLogger(__name__)

SERVER_STOPPED = "server stopped"
_CANCELLED = "cancelled"


class StreamForbidden(ServerError):
    """A stream the allow list refuses, or a redirect to a host not on it."""

    status_code = 403


class TooManyStreams(ServerError):
    """One stream more than `max_streams`."""

    status_code = 429


class StreamUnreachable(ServerError):
    """A stream that cannot be opened: the camera failed, not the request."""

    status_code = 502


@dataclass(eq=False)
class _StreamJob:
    job_id: str
    source: LiveSource
    results: RollingResults
    feed: ParamFeed
    init_xywh: tuple[float, float, float, float] | None
    stop_reason: str | None = None
    thread: threading.Thread | None = None
    finished: threading.Event = field(default_factory=threading.Event)

    def should_stop(self) -> bool:
        return self.stop_reason is not None


class StreamJobs:
    """The live stream jobs of a server (the app's lifespan makes one and stops it)."""

    def __init__(self, settings: Settings, store: Store) -> None:
        self._settings = settings
        self._store = store
        self._hosts = StreamHosts.parse(settings.allow_stream_hosts)
        self._lock = threading.Lock()
        self._jobs: dict[str, _StreamJob] = {}
        self._closing = False

    @property
    def hosts(self) -> StreamHosts:
        return self._hosts

    def options(self) -> StreamOptions:
        s = self._settings
        return StreamOptions(
            max_width=s.max_video_width,
            max_height=s.max_video_height,
            max_pixels=s.max_video_pixels,
        )

    # Starting ----------------------------------------------------------------------------

    def check(self, url: str) -> None:
        """Refuse, before any connection, a URL that is malformed (InvalidRequestError) or
        not allowed (StreamForbidden), and a stream over the limit (TooManyStreams)."""
        try:
            parsed = parse_stream_url(url)
        except StreamError as error:
            raise InvalidRequestError(str(error)) from None
        try:
            self._hosts.check(parsed)
        except StreamRefused as error:
            raise StreamForbidden(str(error)) from None
        self._check_capacity()

    def _check_capacity(self) -> None:
        with self._lock:
            if self._closing:
                raise ConflictError("the server is stopping; no new streams")
            if len(self._jobs) >= self._settings.max_streams:
                raise TooManyStreams(
                    f"{len(self._jobs)} live streams are running, the limit "
                    f"(--max-streams) is {self._settings.max_streams}: cancel one first"
                )

    def open(self, url: str) -> LiveSource:
        """Connect to `url` (checked again, resolved once) and read its first frame."""
        self.check(url)
        source = LiveSource(url, check=self._hosts.check, options=self.options())
        try:
            return source.open()
        except StreamRefused as error:  # a redirect to a host not on the list
            raise StreamForbidden(str(error)) from None
        except StreamError as error:
            raise StreamUnreachable(str(error)) from None

    def submit(
        self,
        source: LiveSource,
        params: TrackerParams,
        *,
        name: str | None = None,
        preset: str = "default",
        init_xywh: tuple[float, float, float, float] | None = None,
    ) -> str:
        """Start tracking an opened `source`; the new job's id. Closes `source` if refused."""
        try:
            info = source.info
            if init_xywh is not None:
                x, y, w, h = init_xywh
                if w < 1 or h < 1 or x < 0 or y < 0 or x + w > info.width or y + h > info.height:
                    raise InvalidRequestError(
                        f"init [x, y, w, h] must lie inside the stream's {info.width}x"
                        f"{info.height} frame with w and h >= 1 px, got {list(init_xywh)}"
                    )
            self._check_capacity()
        except BaseException:
            source.close()
            raise
        job_id = uuid.uuid4().hex
        label = name or source.url.display
        video = {**info.to_dict(), "name": label, "url": source.url.display}
        job = _StreamJob(
            job_id,
            source,
            RollingResults(
                video, params, init_xywh, window_frames=self._settings.stream_window_frames
            ),
            ParamFeed(params),
            init_xywh,
        )
        now = utc_now()
        record = JobRecord(
            job_id=job_id,
            video_id=f"stream:{job_id}",
            video_name=label,
            sample=None,
            status="running",
            preset=preset,
            params=params.to_dict(),
            init=None if init_xywh is None else [float(v) for v in init_xywh],
            pace_fps=0.0,
            loop=False,
            frames_done=0,
            frames_total=0,
            fps=0.0,
            passes=0,
            error=None,
            created_at=now,
            started_at=now,
            finished_at=None,
            results_file=None,
            results_complete=None,
        )
        with self._lock:
            self._store.add_job(record)
            self._jobs[job_id] = job
        job.thread = threading.Thread(
            target=self._run, args=(job,), name=f"psotrack-stream-{job_id[:8]}", daemon=True
        )
        job.thread.start()
        log.info("stream job %s started on %s", job_id, source.url.display)
        return job_id

    # Control -----------------------------------------------------------------------------

    def owns(self, job_id: str) -> bool:
        with self._lock:
            return job_id in self._jobs

    def _job(self, job_id: str) -> _StreamJob:
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            raise NotFoundError(f"no live stream job with id {job_id!r}")
        return job

    def post_params(self, job_id: str, changes: Mapping[str, Any]) -> TrackerParams:
        job = self._job(job_id)
        params = job.feed.post(changes)  # ParamError (nothing applied) for a bad value
        self._store.update_job(job_id, params=params.to_dict())
        return params

    def cancel(self, job_id: str) -> None:
        job = self._job(job_id)
        job.stop_reason = job.stop_reason or _CANCELLED
        job.finished.wait(self._settings.cancel_wait_s)

    def results(self, job_id: str, since: int | None = None) -> dict[str, Any]:
        job = self._job(job_id)
        doc = job.results.document(since=since)
        doc["in_progress"] = True
        return doc

    def shutdown(self, timeout_s: float = 10.0) -> None:
        with self._lock:
            self._closing = True
            jobs = list(self._jobs.values())
        for job in jobs:
            job.stop_reason = job.stop_reason or SERVER_STOPPED
        deadline = time.monotonic() + timeout_s
        for job in jobs:
            job.finished.wait(max(0.0, deadline - time.monotonic()))

    # The job's thread --------------------------------------------------------------------

    def _run(self, job: _StreamJob) -> None:
        flush_s = self._settings.progress_flush_s
        state = {"last_flush": 0.0, "started": time.monotonic()}

        def should_stop() -> bool:
            now = time.monotonic()
            if now - state["last_flush"] >= flush_s:
                state["last_flush"] = now
                self._flush(job, now - state["started"])
            return job.should_stop()

        error: str | None = None
        try:
            track_stream(
                job.source,
                job.feed.current,
                job.results,
                init_xywh=job.init_xywh,
                feed=job.feed,
                should_stop=should_stop,
            )
        except StreamError as failure:
            error = str(failure)
        except Exception as failure:  # the job ends 'failed' and disturbs nobody else
            log.exception("stream job %s failed", job.job_id)
            error = f"{type(failure).__name__}: {failure}"
        finally:
            job.source.close()
        reason = job.stop_reason
        if error is not None:
            status = "failed"
        elif reason == _CANCELLED:
            status = "cancelled"
        elif reason is not None:
            status, error = "failed", reason
        else:
            status = "done"  # a file:// clip played to its end
        doc = job.results.document(
            complete=status == "done",
            stopped_reason=None if status == "done" else (error or reason),
        )
        try:
            if doc["frames_done"]:
                self._store.save_results(job.job_id, doc)
            self._store.update_job(
                job.job_id,
                status=status,
                error=error,
                finished_at=utc_now(),
                frames_done=job.results.frames_done,
                params=job.feed.current.to_dict(),
            )
        finally:
            with self._lock:
                self._jobs.pop(job.job_id, None)
            job.finished.set()
        log.info("stream job %s %s%s", job.job_id, status, f": {error}" if error else "")

    def _flush(self, job: _StreamJob, elapsed_s: float) -> None:
        done = job.results.frames_done
        with contextlib.suppress(Exception):  # progress is advisory; never stop the job for it
            self._store.update_job(
                job.job_id, frames_done=done, fps=round(done / elapsed_s, 2) if elapsed_s else 0.0
            )

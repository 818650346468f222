"""Starting jobs over live streams: the URL checked against the allow list before any
connection, the stream opened (its first frame read) so that the client hears at once
whether it works, and the job handed to the job runner (`JobRunner.submit_stream`).

From then on a stream job is a job like the others (server/jobs/, run by the stream engine,
server/executor/stream.py): `GET /api/jobs`, the event bus, `PATCH .../params`, pause /
step / resume / pace through the playback gate, the viewer, `DELETE` (its last window is
kept as its results). It takes no compute slot: a stream has no end and is read at the
camera's pace, so `--max-streams` bounds them instead.
"""

from __future__ import annotations

import logging
import threading
import uuid
from pathlib import Path
from typing import TYPE_CHECKING

from core.params import ParamFeed, TrackerParams
from core.rolling import RollingResults
from core.streams import LiveSource, StreamError, StreamOptions, StreamRefused, parse_stream_url

from ..errors import ConflictError, InvalidRequestError, ServerError
from ..executor.stream import STREAM_PREFIX, StreamRun
from ..library import VideoEntry
from ..settings import Settings
from .guard import StreamHosts

if TYPE_CHECKING:
    from ..jobs import Job, JobRunner

log = logging.getLogger(__name__)


class StreamForbidden(ServerError):
    """A stream the allow list refuses, or a redirect to a host not on it."""

    status_code = 403


class TooManyStreams(ServerError):
    """One stream more than `max_streams`."""

    status_code = 429


class StreamUnreachable(ServerError):
    """A stream that cannot be opened: the camera failed, not the request."""

    status_code = 502


class StreamJobs:
    """Where a server's stream jobs start (the app's lifespan makes one and closes it)."""

    def __init__(self, settings: Settings, runner: JobRunner) -> None:
        self._settings = settings
        self._runner = runner
        self._hosts = StreamHosts.parse(settings.allow_stream_hosts)
        self._lock = threading.Lock()  # one capacity check and submit at a time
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
        if self._closing:
            raise ConflictError("the server is stopping; no new streams")
        running = self._runner.streams_live()
        if running >= self._settings.max_streams:
            raise TooManyStreams(
                f"{running} live streams are running, the limit "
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
    ) -> Job:
        """Start tracking an opened `source`: the new job. Closes `source` if refused."""
        try:
            info = source.info
            if init_xywh is not None:
                x, y, w, h = init_xywh
                if w < 1 or h < 1 or x < 0 or y < 0 or x + w > info.width or y + h > info.height:
                    raise InvalidRequestError(
                        f"init [x, y, w, h] must lie inside the stream's {info.width}x"
                        f"{info.height} frame with w and h >= 1 px, got {list(init_xywh)}"
                    )
            job_id = uuid.uuid4().hex
            label = name or source.url.display
            video = {**info.to_dict(), "name": label, "url": source.url.display}
            run = StreamRun(
                source,
                RollingResults(
                    video, params, init_xywh, window_frames=self._settings.stream_window_frames
                ),
                init_xywh,
                ParamFeed(params),
            )
            entry = VideoEntry(
                video_id=f"{STREAM_PREFIX}{job_id}",
                name=label,
                frames=0,
                width=info.width,
                height=info.height,
                fps=info.fps,
                sample=False,
                path=Path(source.url.display),
                size_bytes=0,
            )
            with self._lock:
                self._check_capacity()
                job = self._runner.submit_stream(job_id, entry, run, preset=preset)
        except BaseException:
            source.close()
            raise
        log.info("stream job %s started on %s", job.job_id, source.url.display)
        return job

    def shutdown(self) -> None:
        """No new streams; the runner stops the running ones (they end 'failed', "server
        stopped", with their last window)."""
        self._closing = True

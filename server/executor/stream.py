"""The stream engine: a job over a live source (`core.streams.LiveSource`), tracked into a
rolling results window (`core.rolling.RollingResults`) on the job runner's thread for that
job, in the server's own process.

It speaks the job runner's protocol as the local executor's child does: a `started` event,
one `frame` event per tracked frame (with the swarm traces and the image while watched), a
`params` event when a change applies, and the gate callback after each frame while the job
is held (pause, step, pace, a watching viewer). So a stream job is a job like the others:
statuses, events, retuning, pause / step / resume, the viewer. While the gate holds it, the
source keeps reading and its one-frame buffer drops (and counts) what the job does not take:
a paused camera is not queued.

Why a thread and not a child process: the source has to be opened before the job is
answered (201, or 403 / 502 naming why), the allow list's address check must be the one
that connects, and the server reads the rolling window for `?since=` and the recent frames
for the results page. In process, all of that is shared memory; a child would need each of
them sent over the pipe. The cost: a stream job's tracking shares the server's GIL, and a
native crash in its decoder would take the server down (see docs/jobs.md).
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from core.live import track_stream
from core.params import ParamFeed, TrackerParams
from core.rolling import RollingResults
from core.streams import LiveSource, StreamError
from core.types import FrameUpdate

from .spec import EventCallback, GateCallback, JobFailed, JobSpec, VideoRef

log = logging.getLogger(__name__)

STREAM_PREFIX = "stream:"  # a stream job's video id is this and its job id
RECENT_FRAMES = 64  # JPEGs of the newest frames kept for the results page
RECENT_WANTED_S = 10.0  # frames are encoded only this long after someone asked for one
_JPEG_QUALITY = 80


class RecentFrames:
    """The newest frames of a stream job as JPEG, for `GET /api/videos/stream:<id>/frames/N`.

    Encoding costs a few ms a frame, so frames are encoded only while someone asks for them
    (within `wanted_s` of the last request); the newest frame's image is always kept (one
    reference, no copy) so that the first request finds it.
    """

    def __init__(self, keep: int = RECENT_FRAMES, wanted_s: float = RECENT_WANTED_S) -> None:
        self._lock = threading.Lock()
        self._jpegs: deque[tuple[int, bytes]] = deque(maxlen=keep)
        self._latest: tuple[int, np.ndarray] | None = None
        self._wanted_s = wanted_s
        self._asked_at = float("-inf")

    def offer(self, index: int, image: np.ndarray) -> None:
        """A tracked frame (the job's thread)."""
        with self._lock:
            self._latest = (index, image)
            wanted = time.monotonic() - self._asked_at < self._wanted_s
        if wanted:
            jpeg = _jpeg(image)
            with self._lock:
                self._jpegs.append((index, jpeg))

    def get(self, index: int) -> bytes | None:
        """Frame `index` as JPEG if it is still kept, else None."""
        with self._lock:
            self._asked_at = time.monotonic()
            for number, jpeg in reversed(self._jpegs):
                if number == index:
                    return jpeg
            latest = self._latest
        if latest is not None and latest[0] == index:
            return _jpeg(latest[1])
        return None

    def kept(self) -> tuple[int | None, int | None]:
        """(oldest, newest) frame numbers that can be served."""
        with self._lock:
            newest = self._latest[0] if self._latest is not None else None
            oldest = self._jpegs[0][0] if self._jpegs else newest
        return oldest, newest


def _jpeg(image: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, _JPEG_QUALITY])
    if not ok:
        raise ValueError("the frame did not encode as JPEG")
    return bytes(data.tobytes())


@dataclass(eq=False)
class StreamRun:
    """One stream job as the engine runs it: the opened source, the rolling results it fills
    (the server reads them while it runs), the recent frames, and the control state."""

    source: LiveSource
    results: RollingResults
    init_xywh: tuple[float, float, float, float] | None
    feed: ParamFeed
    frames: RecentFrames = field(default_factory=RecentFrames)
    cancel: bool = False
    watch: bool = False
    gated: bool = False
    ended: bool = False  # the source ended by itself (a file:// clip played to its end)

    def document(
        self, *, since: int | None = None, complete: bool = False, stopped_reason: str | None = None
    ) -> dict[str, Any]:
        """The rolling window's results document, its stream counters as they are now (a
        paused job's source still counts the frames it drops)."""
        self.results.set_stream(self.source.stats, url=self.source.url.display)
        for gap in self.source.take_gaps():
            self.results.add_gap(gap)
        return self.results.document(since=since, complete=complete, stopped_reason=stopped_reason)


class StreamExecutor:
    """Runs stream jobs on the calling thread (the job runner's thread for the job).

    `attach(job_id, run)` hands over the opened source before the runner calls `run`."""

    name = "stream"

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._runs: dict[str, StreamRun] = {}

    def attach(self, job_id: str, run: StreamRun) -> None:
        with self._lock:
            self._runs[job_id] = run

    def detach(self, job_id: str) -> StreamRun | None:
        """Take back a source that will not run (the job was refused or cancelled first)."""
        with self._lock:
            return self._runs.pop(job_id, None)

    def get(self, job_id: str) -> StreamRun | None:
        with self._lock:
            return self._runs.get(job_id)

    def start(self) -> None:
        """Nothing to start: jobs run on the caller's thread."""

    def capacity(self) -> int:
        return 0  # stream jobs take no compute slot (they run at the camera's pace)

    def video_ref(self, path: str | os.PathLike[str], name: str) -> VideoRef:
        return VideoRef(name=name, path=os.fspath(path))

    def run(
        self,
        spec: JobSpec,
        on_event: EventCallback,
        *,
        cancelled: Callable[[], bool] = lambda: False,
        gate: GateCallback | None = None,
    ) -> dict[str, Any]:
        """Track the attached source until cancelled or it ends; its last window. Raises
        JobFailed for a stream that fails for good (or a tracker error)."""
        run = self.get(spec.job_id)
        if run is None:
            raise JobFailed(f"stream job {spec.job_id} has no source attached")
        run.cancel = run.cancel or cancelled()
        run.watch, run.gated = run.watch or spec.watch, run.gated or spec.gated
        job_id = spec.job_id
        on_event({"type": "started", "job_id": job_id, "pid": os.getpid(), "worker": "stream"})

        def on_frame(update: FrameUpdate, image: np.ndarray) -> None:
            run.frames.offer(update.index, image)
            event: dict[str, Any] = {
                "type": "frame",
                "job_id": job_id,
                "frame": update.index,
                "tracks": [t.to_dict() for t in update.tracks],
                "frames_done": run.results.frames_done,
            }
            if run.watch:
                event["update"] = update
                event["image"] = image
            on_event(event)
            if run.gated and gate is not None and not run.cancel:
                gate(lambda: False)

        def on_change(frame: int, changed: dict[str, Any], params: TrackerParams) -> None:
            on_event(
                {
                    "type": "params",
                    "job_id": job_id,
                    "frame": frame,
                    "params": params.to_dict(),
                    "changed": changed,
                }
            )

        try:
            track_stream(
                run.source,
                run.feed.current,
                run.results,
                init_xywh=run.init_xywh,
                feed=run.feed,
                on_frame=on_frame,
                on_change=on_change,
                should_stop=lambda: run.cancel,
            )
        except StreamError as failure:
            raise JobFailed(str(failure)) from None
        except Exception as failure:  # the job ends 'failed'; the server and others carry on
            log.exception("stream job %s failed", job_id)
            raise JobFailed(f"{type(failure).__name__}: {failure}") from None
        finally:
            run.source.close()
        run.ended = not run.cancel
        return run.document(complete=run.ended, stopped_reason=None if run.ended else "stopped")

    def forget(self, job_id: str) -> None:
        """The job has ended: drop its source and window (the runner stored its results)."""
        run = self.detach(job_id)
        if run is not None:
            with contextlib.suppress(Exception):
                run.source.close()

    def cancel(self, job_id: str) -> None:
        run = self.get(job_id)
        if run is not None:
            run.cancel = True

    def retune(self, job_id: str, params: Mapping[str, Any]) -> None:
        run = self.get(job_id)
        if run is not None:
            run.feed.post(params)  # the full set: validated by the runner's feed already

    def watch(self, job_id: str, on: bool) -> None:
        run = self.get(job_id)
        if run is not None:
            run.watch = on

    def set_gated(self, job_id: str, on: bool) -> None:
        run = self.get(job_id)
        if run is not None:
            run.gated = on

    def cancel_orphans(self, job_ids: list[str]) -> None:
        """Stream jobs die with the server: nothing is left to stop."""

    def close(self) -> None:
        with self._lock:
            runs = list(self._runs.values())
        for run in runs:
            run.cancel = True

"""The worker-side loop every engine runs for one job (`execute`), in the job's own process
(a local child, or a Dask worker). Imports only the core, the spec and the standard library.

`control` is the engine's channel back to the server: `poll()` (cancel flag and parameter
changes, read at most every `spec.poll_interval_s`), `applied_before()` /
`record_applied()` (the frame each change applied from, so that a retried attempt replays
them at the same frames and gives identical results), `emit(event)` (started, params,
progress and pass events), `watching()` and `frame_done(event)` (each frame's event; it
returns when the next frame may be tracked).
"""

from __future__ import annotations

import contextlib
import os
import socket
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from core.detection_file import parse_detections
from core.frames import open_frames
from core.params import ParamFeed, TrackerParams, make_params
from core.results import track_frames
from core.types import Detections, FrameUpdate

from .spec import JobSpec, VideoRef, VideoUnreachable, WorkerControl


def viewable(update: FrameUpdate) -> FrameUpdate:
    """The update without its per-pixel masks (the viewer does not draw them): what is sent."""
    det = update.detections
    if det.foreground_mask is None and det.changed_mask is None:
        return update
    return replace(update, detections=Detections(det.boxes_xywh, det.areas_px))


# Worker side --------------------------------------------------------------------------------


@contextlib.contextmanager
def _local_path(video: VideoRef) -> Iterator[str]:
    """A readable path for `video`: its own path, or a temporary file holding its bytes."""
    if video.data is None:
        path = str(video.path)
        if not os.access(path, os.R_OK):
            reason = "no such file" if not os.path.exists(path) else "permission denied"
            raise VideoUnreachable(
                f"worker {socket.gethostname()} (pid {os.getpid()}) cannot read {video.name} at "
                f"{path} ({reason}): every worker must see the shared storage at the same path "
                "as the server (--shared-dir)"
            )
        yield path
        return
    fd, tmp = tempfile.mkstemp(prefix="psotrack-", suffix=video.suffix)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(video.data)
        yield tmp
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


class _ControlledFeed(ParamFeed):
    """The core's ParamFeed, fed from the engine's control channel between frames."""

    def __init__(self, params: TrackerParams, take: Callable[[], TrackerParams | None]) -> None:
        super().__init__(params)
        self._take = take

    def take(self) -> TrackerParams | None:
        return self._take()


class _WorkerRun:
    """Cancel polling, change replay and progress for one attempt of one job."""

    def __init__(
        self, spec: JobSpec, control: WorkerControl, params: TrackerParams, frames_total: int
    ) -> None:
        self.spec, self.control = spec, control
        self.params = params
        self.frames_total = frames_total
        self.replay = control.applied_before()
        self.pending: dict[int, dict[str, Any]] = {}
        self.seen: set[int] = set()
        self.cancel = False
        self.frame = spec.start_frame  # the frame `take` is asked for next
        self.last_poll = float("-inf")
        self.started = time.monotonic()
        self.last_emit = self.started
        self.frames_done = 0
        self.buffer: list[dict[str, Any]] = []

    def new_pass(self) -> None:
        self.frame = self.spec.start_frame
        self.frames_done = 0
        self.started = self.last_emit = time.monotonic()

    def should_stop(self) -> bool:
        now = time.monotonic()
        if now - self.last_poll >= self.spec.poll_interval_s:
            self.last_poll = now
            cancel, retunes = self.control.poll()
            self.cancel = self.cancel or cancel
            for rev, params in retunes:
                if rev not in self.seen:
                    self.seen.add(rev)
                    self.pending[rev] = params
        return self.cancel

    def take(self) -> TrackerParams | None:
        frame = self.frame
        self.frame += 1
        due = [rev for rev in sorted(self.pending) if self.replay.get(rev, frame) <= frame]
        scheduled = self.spec.schedule.get(frame)
        if not due and not scheduled:
            return None
        new = self.params
        for rev in due:
            new = make_params(self.pending.pop(rev))
            if rev not in self.replay:
                self.control.record_applied(rev, frame)
        if scheduled:
            new = new.replace(scheduled)
        old_d, new_d = self.params.to_dict(), new.to_dict()
        changed = {k: v for k, v in new_d.items() if old_d[k] != v}
        self.params = new
        if not changed:
            return None
        self.control.emit(
            {
                "type": "params",
                "job_id": self.spec.job_id,
                "frame": frame,
                "params": new_d,
                "changed": changed,
            }
        )
        return new

    def on_frame(self, update: FrameUpdate, frame: np.ndarray) -> None:
        self.frames_done += 1
        record = {"frame": update.index, "tracks": [t.to_dict() for t in update.tracks]}
        if not self.spec.every_frame:
            self.buffer.append(record)
            if self.control.watching():
                self.control.emit(
                    {"type": "view", "job_id": self.spec.job_id, **_view_payload(update, frame)}
                )
            if time.monotonic() - self.last_emit >= self.spec.progress_interval_s:
                self.flush()
            self.control.frame_done({})
            return
        event: dict[str, Any] = {"type": "frame", "job_id": self.spec.job_id, **record}
        if self.control.watching():
            event["update"] = viewable(update)
            event["image"] = frame
        self.control.frame_done(event)

    def flush(self) -> None:
        if self.spec.every_frame:
            return
        now = time.monotonic()
        self.last_emit = now
        elapsed = now - self.started
        self.control.emit(
            {
                "type": "progress",
                "job_id": self.spec.job_id,
                "frames_done": self.frames_done,
                "frames_total": self.frames_total,
                "fps": self.frames_done / elapsed if elapsed > 0 else 0.0,
                "frames": self.buffer,
            }
        )
        self.buffer = []


def _view_payload(update: FrameUpdate, frame: np.ndarray) -> dict[str, Any]:
    """A watched frame for an event channel that carries only plain values (Dask's topic):
    the update pickled and the image as JPEG."""
    import pickle

    import cv2

    ok, jpeg = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 85])
    return {
        "frame": update.index,
        "update_pickle": pickle.dumps(viewable(update)),
        "jpeg": jpeg.tobytes() if ok else b"",
    }


def decode_view(event: Mapping[str, Any]) -> tuple[FrameUpdate, np.ndarray] | None:
    """The (update, image) of a `view` event made by `_view_payload`, or None."""
    import pickle

    import cv2

    try:
        update = pickle.loads(event["update_pickle"])
        image = cv2.imdecode(np.frombuffer(event["jpeg"], np.uint8), cv2.IMREAD_COLOR)
    except Exception:
        return None
    return (update, image) if image is not None else None


def execute(spec: JobSpec, control: WorkerControl) -> dict[str, Any]:
    """Run one job on this worker and return its results document (`complete: false` when
    cancelled). Raises VideoError (VideoUnreachable) for a clip it cannot open.

    A looping job sends each completed pass as a `pass` event (its document) and starts
    again, with the parameters in force, until it is cancelled."""
    detections = (
        None
        if spec.detections_text is None
        else parse_detections(spec.detections_text, source=spec.detections_name or "detections")
    )
    with _local_path(spec.video) as path:
        source = open_frames(path)
        params = make_params(spec.params)
        run = _WorkerRun(spec, control, params, source.info.frames)
        control.emit(
            {
                "type": "started",
                "job_id": spec.job_id,
                "pid": os.getpid(),
                "host": socket.gethostname(),
                "frames_total": source.info.frames,
            }
        )
        passes = 0
        while True:
            doc = track_frames(
                source,
                run.params,
                init_xywh=spec.init_xywh,
                feed=_ControlledFeed(run.params, run.take),
                on_frame=run.on_frame,
                should_stop=run.should_stop,
                start_frame=spec.start_frame,
                detections=detections,
            )
            run.flush()
            # the clip's name, not a temp file's or worker path
            doc["video"]["name"] = spec.video.name
            if not spec.loop or run.cancel or not doc.get("complete", True):
                return doc
            passes += 1
            doc["passes"] = passes
            control.emit({"type": "pass", "job_id": spec.job_id, "passes": passes, "doc": doc})
            source = open_frames(path)
            run.new_pass()

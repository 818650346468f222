"""What every engine shares: the job spec it receives, the control channel its worker
loop talks through, the engine interface the job runner and `psotrack batch` use, and the
errors. Imports only the standard library and `core.frames` (workers import it)."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from core.frames import VideoError

EventCallback = Callable[[dict[str, Any]], None]
# Called after a held frame; blocks until the next frame may go. Its argument says whether
# the job's process died meanwhile.
GateCallback = Callable[[Callable[[], bool]], None]


class JobFailed(Exception):
    """A job ended without a results document; the message is the reason clients see.

    worker_lost: the worker process died (killed, crashed) on every allowed attempt.
    """

    def __init__(self, message: str, *, worker_lost: bool = False) -> None:
        super().__init__(message)
        self.worker_lost = worker_lost


class VideoUnreachable(VideoError):
    """A worker cannot read the clip a job names (shared storage not mounted there)."""


@dataclass(frozen=True)
class VideoRef:
    """The clip of a job: a path every worker can read, or the file's bytes (small clips).

    name: the clip's name as clients know it (used in messages instead of server paths).
    """

    name: str
    path: str | None = None
    data: bytes | None = field(default=None, repr=False)
    suffix: str = ".mp4"

    def __post_init__(self) -> None:
        if (self.path is None) == (self.data is None):
            raise ValueError("a VideoRef has exactly one of path and data")


@dataclass(frozen=True)
class JobSpec:
    """One job as any engine receives it: small and picklable.

    params: the full parameter set (seed included), as `TrackerParams.to_dict()`.
    init_xywh: the first window, or None to detect and track every mover.
    detections_text: an outside detector's boxes, the text of a MOTChallenge det.txt (sent
        with the job, so a worker needs no access to the server's files); None: none.
    detections_name: that file's name, for messages.
    start_frame: skip to this frame and track from it (`init_xywh` is the box there).
    loop: rerun the clip until cancelled; each completed pass is sent as a `pass` event.
    schedule: frame -> parameter changes applied from that frame on (a replay of a run).
    every_frame: send a `frame` event per frame (the local executor) instead of `progress`
        batches every `progress_interval_s` (Dask's event topic).
    gated: start held between frames (see `WorkerControl.frame_done`).
    watch: start sending what a viewer draws (swarm traces and the frame itself).
    """

    job_id: str
    video: VideoRef
    params: dict[str, Any]
    init_xywh: tuple[float, float, float, float] | None = None
    detections_text: str | None = field(default=None, repr=False)
    detections_name: str | None = None
    progress_interval_s: float = 0.5
    poll_interval_s: float = 0.1
    start_frame: int = 0
    loop: bool = False
    schedule: Mapping[int, Mapping[str, Any]] = field(default_factory=dict)
    every_frame: bool = False
    gated: bool = False
    watch: bool = False


class WorkerControl(Protocol):
    """The engine's control channel as the worker-side loop sees it."""

    def poll(self) -> tuple[bool, list[tuple[int, dict[str, Any]]]]:
        """(cancel requested, every parameter change posted so far as (rev, full params))."""
        ...

    def applied_before(self) -> dict[int, int]:
        """rev -> frame of the changes an earlier attempt of this job applied."""
        ...

    def record_applied(self, rev: int, frame: int) -> None: ...

    def emit(self, event: dict[str, Any]) -> None: ...

    def watching(self) -> bool:
        """Whether someone watches the job now (then frames carry the update and the image)."""
        ...

    def frame_done(self, event: dict[str, Any]) -> None:
        """Hand over one tracked frame's event (None-free dict) and return when the next frame
        may be tracked: at once unless the server holds the job (pause, step, pace)."""
        ...


class Executor(Protocol):
    """What the job runner and `psotrack batch` need from an engine.

    `run` blocks the calling thread until the job ends and returns its results document
    (`complete: false` after a cancel), or raises JobFailed. `cancel`, `retune` and `watch`
    may be called from any thread while `run` is running (or just before: `cancelled()` is
    read when the job is registered).
    """

    name: str

    def start(self) -> None: ...

    def capacity(self) -> int: ...

    def video_ref(self, path: str | os.PathLike[str], name: str) -> VideoRef: ...

    def run(
        self,
        spec: JobSpec,
        on_event: EventCallback,
        *,
        cancelled: Callable[[], bool] = lambda: False,
        gate: GateCallback | None = None,
    ) -> dict[str, Any]: ...

    def cancel(self, job_id: str) -> None: ...

    def retune(self, job_id: str, params: Mapping[str, Any]) -> None: ...

    def watch(self, job_id: str, on: bool) -> None: ...

    def cancel_orphans(self, job_ids: list[str]) -> None: ...

    def close(self) -> None: ...

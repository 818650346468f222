"""The job runner: a bounded pool of worker threads that track clips with `core.track_frames`.

A job is `queued` until a worker takes it, then `running`, then `done`, `failed` or
`cancelled`; every transition is stored in SQLite. While a job is live it has:

* a `ParamFeed` (PATCH /params and the viewer's sliders post to it; the tracker takes the
  newest set between frames),
* a stop request (DELETE, or the server stopping) that `should_stop` reads,
* progress (frames done, rate) kept in memory and written to SQLite about once a second,
* a gate between frames for pause / resume / step and for pacing (`pace_fps`),
* subscribers called with every `(FrameUpdate, frame_bgr)` on the job's thread.

`loop` reruns the clip until the job is cancelled (for the start-up demo); each completed
pass replaces the stored results. When the server stops, live jobs end `failed` with
error "server stopped" and their partial results are stored (`complete: false`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import shutil
import threading
import time
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from core.detection_file import DetectionTable, parse_detections
from core.frames import VideoError
from core.params import ParamFeed, TrackerParams
from core.types import FrameUpdate

from .errors import ConflictError, InvalidRequestError, NotFoundError
from .executor import EventMirror, Executor, JobFailed, JobSpec, make_executor
from .library import Library, VideoEntry
from .settings import Settings
from .store import FINAL_STATUSES, JobRecord, Store, utc_now

log = logging.getLogger(__name__)

FrameCallback = Callable[[FrameUpdate, np.ndarray], None]
StatusCallback = Callable[["JobSnapshot"], None]

SERVER_STOPPED = "server stopped"
_CANCELLED = "cancelled"
_FPS_SMOOTHING = 0.2


@dataclass(frozen=True)
class JobSnapshot:
    """A job as clients see it: the stored record with the live state laid over it."""

    job_id: str
    status: str
    video_id: str
    video_name: str
    sample: str | None
    preset: str
    params: dict[str, Any]
    init: list[float] | None
    pace_fps: float
    loop: bool
    paused: bool
    frames_done: int
    frames_total: int
    fps: float
    passes: int
    error: str | None
    created_at: str
    started_at: str | None
    finished_at: str | None
    has_results: bool
    results_complete: bool | None
    detections_name: str | None = None  # the job's detection file, as uploaded (None: none)
    # Where a queued or running job runs: "server" (its threads: per-frame subscription,
    # pause, step and pace work) or the executor's name ("local" processes, "dask").
    # Not kept after the job ends (then "server").
    runs_on: str = "server"

    @property
    def progress(self) -> float:
        if self.status == "done" and not self.loop:
            return 1.0
        return min(1.0, self.frames_done / self.frames_total) if self.frames_total else 0.0

    @property
    def has_detections(self) -> bool:
        return self.detections_name is not None


@dataclass(frozen=True)
class DetectionsFile:
    """A validated MOTChallenge detection file for a new job. `submit` moves it into the
    detections folder as `<job_id>.det.txt` (copies it, with `copy`, e.g. another job's).

    name: the file's name as the client knows it (a label, used in messages).
    """

    path: Path
    name: str
    copy: bool = False


def check_detections(table: DetectionTable, entry: VideoEntry, name: str) -> None:
    """A detection file must not name frames the clip does not have (it would be another
    sequence's); InvalidRequestError otherwise."""
    if entry.frames and table.frame_count > entry.frames:
        raise InvalidRequestError(
            f"detections {name} has boxes on frame {table.frame_count} (frames count from 1) but "
            f"{entry.name} has {entry.frames} frames: is it the file of another sequence?"
        )


@dataclass(eq=False)
class _LiveJob:
    job_id: str
    entry: VideoEntry
    params: TrackerParams
    init_xywh: tuple[float, float, float, float] | None
    loop: bool
    pace_fps: float
    feed: ParamFeed
    cond: threading.Condition = field(default_factory=threading.Condition)
    stop_reason: str | None = None
    paused: bool = False
    step_credits: int = 0
    parked: bool = False
    started: bool = False
    thread_id: int | None = None
    frames_done: int = 0
    frames_seen: int = 0  # over all passes; step waits on it
    fps: float = 0.0
    passes: int = 0
    last_release: float = 0.0
    last_frame_at: float = 0.0
    parked_s: float = 0.0
    last_flush: float = 0.0
    subscribers: dict[int, FrameCallback] = field(default_factory=dict)
    # What the tracker produced so far in this pass (guarded by `cond`), for the results of
    # a running job and for the partial results of one that fails mid-clip.
    mirror: Any = None
    mirror_params: TrackerParams | None = None
    finished: threading.Event = field(default_factory=threading.Event)
    start_frame: int = 0  # track from this frame of the clip on
    pause_after: int | None = None  # pause once this frame is tracked (a replay to a frame)
    schedule: dict[int, dict[str, Any]] = field(default_factory=dict)  # frame -> changes from it on
    executor: Executor | None = None  # set while the job runs on an executor, not on this thread
    detections_path: Path | None = None  # the job's detection file (MOTChallenge det.txt)
    detections_name: str | None = None
    attempts: int = 0  # started attempts on an executor (a lost worker's job is retried)

    def should_stop(self) -> bool:
        return self.stop_reason is not None

    def request_stop(self, reason: str) -> None:
        with self.cond:
            if self.stop_reason is None:
                self.stop_reason = reason
            self.cond.notify_all()
            executor = self.executor
        if executor is not None:
            executor.cancel(self.job_id)


class JobRunner:
    """Runs tracking jobs on `settings.workers` threads. Start with `start()`, end with
    `shutdown()` (the app's lifespan does both)."""

    def __init__(
        self,
        settings: Settings,
        store: Store,
        library: Library,
        *,
        executor: Executor | None = None,
    ) -> None:
        self._settings = settings
        # Jobs that need this process (paced, looping, replays: the viewer's) always run on
        # the runner's threads; with an executor, the others run there (see `_on_executor`).
        self._executor = executor
        self._store = store
        self._library = library
        self._lock = threading.Lock()
        self._live: dict[str, _LiveJob] = {}
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._threads: list[threading.Thread] = []
        self._watchers: dict[int, StatusCallback] = {}
        self._next_token = 0
        self._closing = False

    # Lifecycle ------------------------------------------------------------------------

    def start(self, *, interrupted: list[str] | None = None) -> None:
        """Start the executor (if the settings name one) and the worker threads; `interrupted`
        jobs of a previous server are told to stop wherever they still run."""
        settings = self._settings
        if self._executor is None and (
            settings.engine != "local" or settings.local_jobs == "process"
        ):
            self._executor = make_executor(
                settings.engine,
                workers=settings.workers,
                max_attempts=settings.max_attempts,
                shared_dir=None if settings.shared_dir is None else str(settings.shared_dir),
                inline_max_bytes=settings.inline_video_max_bytes,
            )
        if self._executor is not None:
            self._executor.start()
            if interrupted:
                self._executor.cancel_orphans(interrupted)
        slots = (
            settings.workers
            if self._executor is None
            else max(settings.workers, self._executor.capacity())
        )
        for number in range(slots):
            thread = threading.Thread(target=self._work, name=f"psotrack-job-{number}", daemon=True)
            thread.start()
            self._threads.append(thread)

    def shutdown(self, *, reason: str = SERVER_STOPPED, timeout_s: float = 10.0) -> None:
        """Stop every live job (they end `failed` with `reason`) and the worker threads."""
        with self._lock:
            self._closing = True
            live = list(self._live.values())
        for job in live:
            if self._store.update_job(
                job.job_id,
                only_if_status=("queued",),
                status="failed",
                error=reason,
                finished_at=utc_now(),
            ):
                self._forget(job)
                self._notify(job.job_id)
            job.request_stop(reason)
        for _ in self._threads:
            self._queue.put(None)
        deadline = time.monotonic() + timeout_s
        for thread in self._threads:
            thread.join(max(0.0, deadline - time.monotonic()))
            if thread.is_alive():
                log.warning("%s did not stop within %.0f s", thread.name, timeout_s)
        self._threads.clear()
        if self._executor is not None:
            self._executor.close()

    # Jobs -----------------------------------------------------------------------------

    def submit(
        self,
        entry: VideoEntry,
        params: TrackerParams,
        *,
        preset: str = "default",
        init_xywh: tuple[float, float, float, float] | None = None,
        pace_fps: float = 0.0,
        loop: bool = False,
        start_frame: int = 0,
        pause_after: int | None = None,
        schedule: Mapping[int, Mapping[str, Any]] | None = None,
        detections: DetectionsFile | None = None,
    ) -> JobSnapshot:
        """Queue a job on `entry`; raises InvalidRequestError for a window outside the frame.

        `start_frame`: skip to that frame and track from it (`init_xywh` is the box there).
        `pause_after`: hold the job once that frame is tracked. `schedule`: parameter changes
        posted so that they apply from the given frames (to replay a run exactly).
        `detections`: an outside detector's boxes (validated by the caller), for births; not
        with `init_xywh`."""
        if init_xywh is not None:
            check_init(init_xywh, entry)
        if init_xywh is not None and detections is not None:
            raise InvalidRequestError(
                "detections give births to multi-target tracking; with init one "
                "window is tracked and nothing is born: give one or the other"
            )
        if detections is not None and params.births == "motion":
            raise InvalidRequestError(
                "a detections file starts tracks only with params.births 'detector' "
                "or 'both'; this job has births 'motion'"
            )
        if not 0 <= start_frame < max(entry.frames, 1):
            raise InvalidRequestError(
                f"start_frame must be in [0, {entry.frames - 1}], got {start_frame}"
            )
        if pause_after is not None and not start_frame <= pause_after < max(entry.frames, 1):
            raise InvalidRequestError(
                f"pause_after must be in [{start_frame}, {entry.frames - 1}], got {pause_after}"
            )
        if pace_fps < 0:
            raise InvalidRequestError(
                f"pace_fps must be >= 0 (0 = as fast as possible), got {pace_fps}"
            )
        job_id = uuid.uuid4().hex
        stored: Path | None = None
        if detections is not None:
            stored = self._settings.detections_dir / f"{job_id}.det.txt"
            stored.parent.mkdir(parents=True, exist_ok=True)
            if detections.copy:
                shutil.copyfile(detections.path, stored)
            else:
                os.replace(detections.path, stored)
        record = JobRecord(
            job_id=job_id,
            video_id=entry.video_id,
            video_name=entry.name,
            sample=entry.name if entry.sample else None,
            status="queued",
            preset=preset,
            params=params.to_dict(),
            init=None if init_xywh is None else [float(v) for v in init_xywh],
            pace_fps=float(pace_fps),
            loop=loop,
            frames_done=0,
            frames_total=entry.frames,
            fps=0.0,
            passes=0,
            error=None,
            created_at=utc_now(),
            started_at=None,
            finished_at=None,
            results_file=None,
            results_complete=None,
            detections_file=None if stored is None else stored.name,
            detections_name=None if detections is None else detections.name,
        )
        job = _LiveJob(
            job_id,
            entry,
            params,
            init_xywh,
            loop,
            float(pace_fps),
            ParamFeed(params),
            start_frame=start_frame,
            pause_after=pause_after,
            schedule={int(k): dict(v) for k, v in (schedule or {}).items()},
            detections_path=stored,
            detections_name=record.detections_name,
        )
        try:
            with self._lock:
                if self._closing:
                    raise ConflictError("the server is stopping; no new jobs")
                self._store.add_job(record)
                self._live[job_id] = job
        except BaseException:
            if stored is not None:
                with contextlib.suppress(FileNotFoundError):
                    stored.unlink()
            raise
        self._queue.put(job_id)
        self._notify(job_id)
        return self.get(job_id)

    def detections_of(self, job_id: str) -> DetectionsFile | None:
        """The detection file of a job, to give a new job the same one (None: it has none)."""
        record = self._store.get_job(job_id)
        if record is None:
            raise NotFoundError(f"no job with id {job_id!r}")
        if record.detections_file is None:
            return None
        return DetectionsFile(
            self._settings.detections_dir / Path(record.detections_file).name,
            record.detections_name or record.detections_file,
            copy=True,
        )

    def remove_orphan_detections(self) -> list[str]:
        """Delete files in the detections folder that no stored job owns (left by a process
        killed during a submit). Start-up only; their names."""
        folder = self._settings.detections_dir
        if not folder.is_dir():
            return []
        owned = {r.detections_file for r in self._store.list_jobs() if r.detections_file}
        removed = []
        for path in folder.iterdir():
            if path.is_file() and path.name not in owned:
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()
                    removed.append(path.name)
        return removed

    def get(self, job_id: str) -> JobSnapshot:
        record = self._store.get_job(job_id)
        if record is None:
            raise NotFoundError(f"no job with id {job_id!r}")
        return self._snapshot(record)

    def list_jobs(self, status: str | None = None) -> list[JobSnapshot]:
        return [self._snapshot(r) for r in self._store.list_jobs(status)]

    def active_jobs(self) -> list[JobSnapshot]:
        """Queued and running jobs, oldest first."""
        with self._lock:
            ids = list(self._live)
        snapshots = []
        for job_id in ids:
            record = self._store.get_job(job_id)
            if record is not None and record.status not in FINAL_STATUSES:
                snapshots.append(self._snapshot(record))
        return sorted(snapshots, key=lambda s: s.created_at)

    def cancel(self, job_id: str) -> JobSnapshot:
        """Cancel a queued or running job; waits (up to settings.cancel_wait_s) for it to stop."""
        job = self._live_job(job_id, "cancel")
        if self._store.update_job(
            job_id, only_if_status=("queued",), status="cancelled", finished_at=utc_now()
        ):
            job.request_stop(_CANCELLED)
            self._forget(job)
            self._notify(job_id)
            return self.get(job_id)
        job.request_stop(_CANCELLED)
        if not _on_job_thread(job):
            job.finished.wait(self._settings.cancel_wait_s)
        return self.get(job_id)

    def results(self, job_id: str) -> dict[str, Any]:
        """The results document of an ended job. A running job gives its results so far
        (`complete: false`, `in_progress: true`), a looping one its latest complete pass."""
        record = self._store.get_job(job_id)
        if record is None:
            raise NotFoundError(f"no job with id {job_id!r}")
        if record.status not in FINAL_STATUSES and not (record.loop and record.results_file):
            with self._lock:
                job = self._live.get(job_id)
            doc = (
                self._partial_document(job)
                if job is not None and record.status == "running"
                else None
            )
            if doc is None:
                raise ConflictError(f"job {job_id} is {record.status} and has no results yet")
            doc["in_progress"] = True
            return doc
        doc = self._store.load_results(job_id)
        if doc is None:
            raise ConflictError(
                f"job {job_id} ended {record.status} without results"
                + (f": {record.error}" if record.error else "")
            )
        # Results stored by earlier versions named an upload by its stored file (`<id>.mp4`).
        doc.setdefault("video", {})["name"] = record.video_name
        return doc

    # Control (the REST API and the viewer use the same calls) --------------------------

    def post_params(self, job_id: str, changes: Mapping[str, Any]) -> TrackerParams:
        """Retune a queued or running job from its next frame on; raises ParamError (nothing
        applied) for an unknown name or a value out of range."""
        job = self._live_job(job_id, "retune")
        params = job.feed.post(changes)
        self._store.update_job(job_id, params=params.to_dict())
        executor = job.executor
        if executor is not None:
            executor.retune(job_id, params.to_dict())
        return params

    def pause(self, job_id: str, *, wait_s: float = 5.0) -> JobSnapshot:
        """Hold a running job after its current frame; returns once it is held (or `wait_s`)."""
        job = self._running_job(job_id, "pause")
        with job.cond:
            job.paused = True
            job.step_credits = 0
            if not _on_job_thread(job):  # called from a frame callback: it cannot wait for itself
                job.cond.wait_for(
                    lambda: job.parked or job.should_stop() or job.finished.is_set(), wait_s
                )
        return self.get(job_id)

    def resume(self, job_id: str) -> JobSnapshot:
        job = self._running_job(job_id, "resume")
        with job.cond:
            job.paused = False
            job.step_credits = 0
            job.cond.notify_all()
        return self.get(job_id)

    def step(self, job_id: str, *, wait_s: float = 5.0) -> JobSnapshot:
        """Let exactly one more frame through a paused job (pausing it if it was not), and
        return once that frame is done (or `wait_s`)."""
        job = self._running_job(job_id, "step")
        with job.cond:
            target = job.frames_seen + 1
            job.paused = True
            job.step_credits += 1
            job.cond.notify_all()
            if not _on_job_thread(job):
                job.cond.wait_for(
                    lambda: (
                        (job.frames_seen >= target and job.parked)
                        or job.should_stop()
                        or job.finished.is_set()
                    ),
                    wait_s,
                )
        return self.get(job_id)

    def set_pace(self, job_id: str, pace_fps: float) -> JobSnapshot:
        """Frames per second a live job is held to (0 = as fast as possible)."""
        if not 0 <= pace_fps <= 1000:
            raise InvalidRequestError(f"pace_fps must be in [0, 1000], got {pace_fps}")
        job = self._live_job(job_id, "pace")
        with job.cond:
            job.pace_fps = float(pace_fps)
            job.cond.notify_all()
        self._store.update_job(job_id, pace_fps=float(pace_fps))
        return self.get(job_id)

    def subscribe(self, job_id: str, callback: FrameCallback) -> Callable[[], None]:
        """Call `callback(update, frame_bgr)` on the job's thread after every frame; returns
        the function that unsubscribes. Keep callbacks cheap; their exceptions are logged."""
        job = self._live_job(job_id, "subscribe to")
        with self._lock:
            token = self._next_token
            self._next_token += 1
            job.subscribers[token] = callback

        def unsubscribe() -> None:
            with self._lock:
                job.subscribers.pop(token, None)

        return unsubscribe

    def watch(self, callback: StatusCallback) -> Callable[[], None]:
        """Call `callback(snapshot)` whenever any job changes status (on the thread that
        changed it); returns the function that stops watching."""
        with self._lock:
            token = self._next_token
            self._next_token += 1
            self._watchers[token] = callback

        def unwatch() -> None:
            with self._lock:
                self._watchers.pop(token, None)

        return unwatch

    # Internals ------------------------------------------------------------------------

    def _live_job(self, job_id: str, action: str) -> _LiveJob:
        with self._lock:
            job = self._live.get(job_id)
        if job is not None:
            return job
        record = self._store.get_job(job_id)
        if record is None:
            raise NotFoundError(f"no job with id {job_id!r}")
        raise ConflictError(f"cannot {action} job {job_id}: it is {record.status}")

    def _running_job(self, job_id: str, action: str) -> _LiveJob:
        job = self._live_job(job_id, action)
        if not job.started or job.finished.is_set() or job.should_stop():
            status = "queued" if not job.started else "ending"
            raise ConflictError(f"cannot {action} job {job_id}: it is {status}, not running")
        if job.executor is not None:
            raise ConflictError(
                f"cannot {action} job {job_id}: it runs on the {job.executor.name} "
                "executor; pause, step and pace apply to paced or looping jobs"
            )
        return job

    def _forget(self, job: _LiveJob) -> None:
        with self._lock:
            self._live.pop(job.job_id, None)
        job.finished.set()
        with job.cond:
            job.cond.notify_all()

    def _snapshot(self, record: JobRecord) -> JobSnapshot:
        with self._lock:
            job = self._live.get(record.job_id)
        live = job is not None and record.status == "running"
        return JobSnapshot(
            job_id=record.job_id,
            status=record.status,
            video_id=record.video_id,
            video_name=record.video_name,
            sample=record.sample,
            preset=record.preset,
            params=job.feed.current.to_dict() if job is not None else record.params,
            init=record.init,
            pace_fps=job.pace_fps if job is not None else record.pace_fps,
            loop=record.loop,
            paused=bool(live and job is not None and job.paused),
            frames_done=job.frames_done if live and job is not None else record.frames_done,
            frames_total=record.frames_total,
            fps=round(job.fps, 2) if live and job is not None else record.fps,
            passes=job.passes if live and job is not None else record.passes,
            error=record.error,
            created_at=record.created_at,
            started_at=record.started_at,
            finished_at=record.finished_at,
            has_results=record.results_file is not None,
            results_complete=record.results_complete,
            detections_name=record.detections_name,
            runs_on=self._executor.name
            if self._executor is not None and job is not None and self._on_executor(job)
            else "server",
        )

    def _notify(self, job_id: str) -> None:
        with self._lock:
            watchers = list(self._watchers.values())
        if not watchers:
            return
        try:
            snapshot = self.get(job_id)
        except NotFoundError:
            return
        for callback in watchers:
            try:
                callback(snapshot)
            except Exception:
                log.exception("job status watcher failed")

    def _work(self) -> None:
        while True:
            job_id = self._queue.get()
            if job_id is None:
                return
            with self._lock:
                job = self._live.get(job_id)
            if job is None or job.should_stop():
                continue
            try:
                if self._on_executor(job):
                    self._run_on_executor(job)
                else:
                    self._run(job)
            except Exception:  # the runner's own bug; the job still must not stay 'running'
                log.exception("job %s crashed the runner", job_id)
                self._store.update_job(
                    job_id,
                    status="failed",
                    error="internal error in the job runner",
                    finished_at=utc_now(),
                )
            finally:
                self._forget(job)
                self._notify(job_id)

    def _run(self, job: _LiveJob) -> None:
        from core.results import ResultsBuilder, track_frames

        if not self._store.update_job(
            job.job_id, only_if_status=("queued",), status="running", started_at=utc_now()
        ):
            return
        job.started = True
        job.thread_id = threading.get_ident()
        self._notify(job.job_id)
        log.info("job %s started on %s", job.job_id, job.entry.name)
        saved_complete = False  # a looping job's completed pass is kept over a partial one
        doc: dict[str, Any] | None = None
        error: str | None = None
        try:
            detections = self._read_detections(job)
            source = self._library.open(job.entry)
            while True:
                params = job.feed.current
                with job.cond:
                    job.mirror = ResultsBuilder(
                        {**source.info.to_dict(), "name": job.entry.name},
                        params,
                        job.init_xywh,
                        start_frame=job.start_frame,
                    )
                    job.mirror_params = params
                job.frames_done = 0
                job.last_release = job.last_frame_at = time.monotonic()
                doc = track_frames(
                    source,
                    params,
                    init_xywh=job.init_xywh,
                    feed=job.feed,
                    start_frame=job.start_frame,
                    detections=detections,
                    on_frame=self._frame_hook(job),
                    should_stop=job.should_stop,
                )
                # The clip as the client named it (an upload's file name), not the stored file's.
                doc["video"]["name"] = job.entry.name
                if job.should_stop():
                    break
                if not doc.get("complete", True):
                    # The clip stopped decoding before its end (truncated or corrupt): the job
                    # fails with the core's reason and keeps the frames tracked so far.
                    error = str(doc.get("stopped_reason") or "the video ended early")
                    error = error.replace(str(job.entry.path), job.entry.name)
                    break
                # Results first, then the count: a client that sees pass N can read its results.
                if job.loop:
                    doc["passes"] = job.passes + 1
                self._store.save_results(job.job_id, doc)
                job.passes += 1
                saved_complete = bool(doc.get("complete", True))
                if not job.loop:
                    break
        except Exception as exc:  # a failing job ends 'failed' and disturbs nobody else
            if isinstance(exc, VideoError):
                log.warning("job %s failed: %s", job.job_id, exc)
            else:
                log.exception("job %s failed", job.job_id)
            # Name the clip as the client knows it, not by its path on the server.
            error = (str(exc) or type(exc).__name__).replace(str(job.entry.path), job.entry.name)
            doc = self._partial_document(job, stopped_reason=f"failed: {error}")
        reason = job.stop_reason
        if error is not None:
            status = "failed"
        elif reason == _CANCELLED:
            status = "cancelled"
        elif reason is not None:
            status, error = "failed", reason
        else:
            status = "done"
        if doc is not None and status != "done" and not saved_complete:
            self._store.save_results(job.job_id, doc)  # partial: the core says complete: false
        frames_done = job.frames_done
        self._store.update_job(
            job.job_id,
            status=status,
            error=error,
            finished_at=utc_now(),
            frames_done=frames_done,
            fps=round(self._final_fps(doc, job), 2),
            passes=job.passes,
            params=job.feed.current.to_dict(),
        )
        log.info(
            "job %s %s after %d frames%s",
            job.job_id,
            status,
            frames_done,
            f": {error}" if error else "",
        )

    def _on_executor(self, job: _LiveJob) -> bool:
        return (
            self._executor is not None
            and not job.loop
            and job.pace_fps == 0
            and job.start_frame == 0
            and job.pause_after is None
            and not job.schedule
        )

    def _run_on_executor(self, job: _LiveJob) -> None:
        """Run `job` on the executor: its events update progress and the results so far."""
        executor = self._executor
        assert executor is not None
        if not self._store.update_job(
            job.job_id, only_if_status=("queued",), status="running", started_at=utc_now()
        ):
            return
        job.started = True
        self._notify(job.job_id)
        params = job.feed.current
        doc: dict[str, Any] | None = None
        error: str | None = None
        info = {
            "name": job.entry.name,
            "frames": job.entry.frames,
            "width": job.entry.width,
            "height": job.entry.height,
            "fps": job.entry.fps,
        }
        flush_s = self._settings.progress_flush_s

        def on_event(event: dict[str, Any]) -> None:
            if event.get("type") == "started":
                with job.cond:
                    job.attempts += 1
                    job.mirror = EventMirror(info, params, job.init_xywh)
                    job.frames_done = 0
                log.info(
                    "job %s attempt %d started on %s (pid %s)",
                    job.job_id,
                    job.attempts,
                    event.get("worker") or event.get("host"),
                    event.get("pid"),
                )
            elif event.get("type") == "progress" and job.mirror is not None:
                with job.cond:
                    job.mirror.add_event(event)
                    job.frames_done = int(event["frames_done"])
                    job.fps = float(event["fps"])
                now = time.monotonic()
                if now - job.last_flush >= flush_s:
                    job.last_flush = now
                    self._store.update_job(
                        job.job_id, frames_done=job.frames_done, fps=round(job.fps, 2)
                    )

        try:
            detections_text = None
            if job.detections_path is not None:
                detections_text = _read_text(job.detections_path, job.detections_name)
            spec = JobSpec(
                job.job_id,
                executor.video_ref(job.entry.path, job.entry.name),
                params.to_dict(),
                job.init_xywh,
                detections_text=detections_text,
                detections_name=job.detections_name,
            )
            with job.cond:
                job.executor = executor
            log.info(
                "job %s started on %s (%s executor)", job.job_id, job.entry.name, executor.name
            )
            doc = executor.run(spec, on_event, cancelled=job.should_stop)
            if not doc.get("complete", True) and job.stop_reason is None:
                error = str(doc.get("stopped_reason") or "the video ended early")
        except (JobFailed, OSError) as exc:
            error = (str(exc) or type(exc).__name__).replace(str(job.entry.path), job.entry.name)
            log.warning("job %s failed: %s", job.job_id, error)
            doc = self._partial_document(job, stopped_reason=f"failed: {error}")
        finally:
            with job.cond:
                job.executor = None
        reason = job.stop_reason
        if error is None and reason is not None:
            status, error = ("cancelled", None) if reason == _CANCELLED else ("failed", reason)
        else:
            status = "failed" if error is not None else "done"
        if doc is not None:
            if status == "done":
                job.passes = 1
            self._store.save_results(job.job_id, doc)
            job.frames_done = int(doc.get("frames_done", job.frames_done))
        self._store.update_job(
            job.job_id,
            status=status,
            error=error,
            finished_at=utc_now(),
            frames_done=job.frames_done,
            fps=round(float((doc or {}).get("timing", {}).get("frames_per_second", job.fps)), 2),
            passes=job.passes,
            params=job.feed.current.to_dict(),
        )
        log.info(
            "job %s %s after %d frames on %d attempt(s)%s",
            job.job_id,
            status,
            job.frames_done,
            job.attempts,
            f": {error}" if error else "",
        )

    @staticmethod
    def _read_detections(job: _LiveJob) -> DetectionTable | None:
        if job.detections_path is None:
            return None
        name = job.detections_name or job.detections_path.name
        return parse_detections(_read_text(job.detections_path, name), source=name)

    @staticmethod
    def _final_fps(doc: dict[str, Any] | None, job: _LiveJob) -> float:
        if job.pace_fps > 0 or doc is None:
            return job.fps
        return float(doc.get("timing", {}).get("frames_per_second", job.fps))

    @staticmethod
    def _partial_document(job: _LiveJob, **extra: Any) -> dict[str, Any] | None:
        """The results so far of the current pass, or None before its first frame."""
        with job.cond:
            if job.mirror is None or not job.mirror.frames:
                return None
            doc = job.mirror.document(complete=False, **extra)
            # Copies, so that serialising it does not race the job thread's appends.
            doc["frames"] = list(doc["frames"])
            doc["param_changes"] = list(doc["param_changes"])
            return doc

    def _frame_hook(self, job: _LiveJob) -> FrameCallback:
        flush_s = self._settings.progress_flush_s

        def on_frame(update: FrameUpdate, frame: np.ndarray) -> None:
            with job.cond:
                if job.mirror_params is not None and update.params != job.mirror_params:
                    job.mirror.record_change(update.index, job.mirror_params, update.params)
                job.mirror_params = update.params
                job.mirror.add(update)
            now = time.monotonic()
            elapsed = now - job.last_frame_at - job.parked_s  # time held by pause does not count
            job.last_frame_at, job.parked_s = now, 0.0
            if elapsed > 0:
                rate = 1.0 / elapsed
                job.fps = (
                    rate if job.fps == 0 else (1 - _FPS_SMOOTHING) * job.fps + _FPS_SMOOTHING * rate
                )
            with job.cond:
                job.frames_done = update.index + 1
                job.frames_seen += 1
                job.cond.notify_all()
            with self._lock:
                subscribers = list(job.subscribers.values())
            for callback in subscribers:
                try:
                    callback(update, frame)
                except Exception:
                    log.exception("frame subscriber of job %s failed", job.job_id)
            if now - job.last_flush >= flush_s:
                job.last_flush = now
                self._store.update_job(
                    job.job_id,
                    frames_done=job.frames_done,
                    fps=round(job.fps, 2),
                    passes=job.passes,
                )
            scheduled = job.schedule.get(update.index + 1)
            if scheduled:  # taken by the tracker before the next frame: applies from it
                job.feed.post(scheduled)
            if job.pause_after == update.index:
                with job.cond:
                    job.paused = True
                    job.step_credits = 0
            self._gate(job)

        return on_frame

    @staticmethod
    def _gate(job: _LiveJob) -> None:
        """Hold the job between frames: pacing, then pause until resumed or stepped."""
        with job.cond:
            while job.pace_fps > 0 and not job.should_stop() and not job.paused:
                delay = job.last_release + 1.0 / job.pace_fps - time.monotonic()
                if delay <= 0:
                    break
                job.cond.wait(delay)
            if job.paused and not job.should_stop():
                job.parked = True
                job.cond.notify_all()
                parked_at = time.monotonic()
                job.cond.wait_for(
                    lambda: not job.paused or job.step_credits > 0 or job.should_stop()
                )
                job.parked = False
                job.parked_s += time.monotonic() - parked_at
                if job.paused and job.step_credits > 0:
                    job.step_credits -= 1
            job.last_release = time.monotonic()


def _read_text(path: Path, name: str | None) -> str:
    """A stored detection file's text; OSError naming the file as the client knows it."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as error:
        raise OSError(
            f"cannot read the job's detections {name or path.name}: {error.strerror or error}"
        ) from None


def _on_job_thread(job: _LiveJob) -> bool:
    return job.thread_id == threading.get_ident()


def check_init(init_xywh: tuple[float, float, float, float], entry: VideoEntry) -> None:
    """The first window must have a positive size and lie inside the frame."""
    x, y, w, h = init_xywh
    if w < 1 or h < 1:
        raise InvalidRequestError(
            f"init [x, y, w, h] must have w and h >= 1 px, got {list(init_xywh)}"
        )
    if x < 0 or y < 0 or x + w > entry.width or y + h > entry.height:
        raise InvalidRequestError(
            f"init [x, y, w, h] must lie inside the {entry.width}x{entry.height} frame, got "
            f"{list(init_xywh)}"
        )

"""The job runner: a queue, compute slots, and a thread per running job that drives its
backend (one child process per local job, or a Dask task; a live stream job is tracked on
that thread by the stream engine, `server.executor.stream`, and takes no slot).

A job is `queued` until a compute slot is free, then `running`, then `done`, `failed` or
`cancelled`; every transition is stored in SQLite and published on the event bus. The
job's worker streams events back: progress and tracks every frame, parameter changes as
they take effect, and, while someone subscribes (the viewer), each frame's swarm traces
and image. While a job is live it has:

* a `ParamFeed` (PATCH /params and the viewer's sliders post to it; the worker applies the
  newest set from its next frame),
* a stop request (DELETE, or the server stopping),
* progress (frames done, rate) kept in memory and written to SQLite about once a second,
* a playback gate (`gate.PlaybackGate`) for pause / resume / step and pacing,
* subscribers called with every `(FrameUpdate, frame_bgr)`; the worker is held in step
  with them, so a change they post applies from the next frame.

Compute slots (`settings.workers`) bound how many jobs track at once. A job that waits at
its gate (paused, or waiting for its pace) gives its slot back, so queued work runs; it
takes one again, before queued jobs, to go on. At most `settings.max_live_jobs` jobs are
live (queued or running); one more is refused (429) and nothing queued is dropped.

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

from core.params import ParamFeed, TrackerParams
from core.results import ResultsBuilder
from core.types import FrameUpdate

from ..errors import ConflictError, InvalidRequestError, NotFoundError, TooManyJobsError
from ..executor.spec import Executor, JobFailed, JobSpec
from ..executor.stream import StreamRun
from ..executor.worker import decode_view
from ..library import Library, VideoEntry
from ..settings import Settings
from ..store import FINAL_STATUSES, JobRecord, Store, utc_now
from .backends import Backends
from .events import EventBus, JobEvent
from .gate import PlaybackGate
from .model import DetectionsFile, Job, LiveState, check_init

log = logging.getLogger(__name__)

FrameCallback = Callable[[FrameUpdate, np.ndarray], None]

SERVER_STOPPED = "server stopped"
_CANCELLED = "cancelled"
_FPS_SMOOTHING = 0.2


class Slots:
    """Compute slots: `n` jobs track at once. A job that comes back from its gate takes the
    next free slot before any queued job does."""

    def __init__(self, n: int) -> None:
        self._free = n
        self._resuming = 0
        self._cond = threading.Condition()

    def acquire(self, *, resume: bool, give_up: Callable[[], bool]) -> bool:
        """Wait for a slot; False (none taken) once `give_up()` is true."""
        with self._cond:
            if resume:
                self._resuming += 1
            try:
                while self._free == 0 or (not resume and self._resuming > 0):
                    if give_up():
                        return False
                    self._cond.wait(0.1)
                self._free -= 1
                return True
            finally:
                if resume:
                    self._resuming -= 1

    def release(self) -> None:
        with self._cond:
            self._free += 1
            self._cond.notify_all()


@dataclass(eq=False)
class _LiveJob:
    job_id: str
    entry: VideoEntry
    init_xywh: tuple[float, float, float, float] | None
    loop: bool
    feed: ParamFeed
    gate: PlaybackGate
    start_frame: int = 0  # track from this frame of the clip on
    schedule: dict[int, dict[str, Any]] = field(default_factory=dict)  # frame -> changes from it on
    detections_path: Path | None = None  # the job's detection file (MOTChallenge det.txt)
    detections_name: str | None = None
    stop_reason: str | None = None
    started: bool = False
    thread_id: int | None = None
    frames_done: int = 0
    fps: float = 0.0
    passes: int = 0
    saved_complete: bool = False  # a looping job's completed pass is kept over a partial one
    last_frame_at: float = 0.0
    last_flush: float = 0.0
    subscribers: dict[int, FrameCallback] = field(default_factory=dict)
    # What the worker sent so far in this pass (guarded by `cond`), for the results of a
    # running job and for the partial results of one that fails mid-clip.
    mirror: ResultsBuilder | None = None
    finished: threading.Event = field(default_factory=threading.Event)
    backend: Executor | None = None  # set while the job runs
    holds_slot: bool = False
    attempts: int = 0
    worker_pid: int | None = None  # the process tracking it (a local child or a Dask worker)
    stream: StreamRun | None = None  # a live stream's source and rolling window (no end)

    @property
    def cond(self) -> threading.Condition:
        return self.gate.cond

    @property
    def held(self) -> bool:
        """Whether the worker waits after each frame (for the gate, or for subscribers)."""
        return self.gate.holds or bool(self.subscribers)

    def should_stop(self) -> bool:
        return self.stop_reason is not None

    def request_stop(self, reason: str) -> None:
        with self.cond:
            if self.stop_reason is None:
                self.stop_reason = reason
            self.cond.notify_all()
            backend = self.backend
        if backend is not None:
            backend.cancel(self.job_id)


class JobRunner:
    """Runs tracking jobs on compute slots. Start with `start()`, end with `shutdown()`
    (the app's lifespan does both). `events` is the job event bus."""

    def __init__(
        self,
        settings: Settings,
        store: Store,
        library: Library,
        *,
        executor: Executor | None = None,
    ) -> None:
        self._settings = settings
        self._backends = Backends(settings, executor)
        self._store = store
        self._library = library
        self._lock = threading.Lock()
        self._live: dict[str, _LiveJob] = {}
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._slots = Slots(settings.workers)
        self._dispatcher: threading.Thread | None = None
        self._threads: dict[str, threading.Thread] = {}
        self._next_token = 0
        self._closing = False
        self.events = EventBus()

    # Lifecycle ------------------------------------------------------------------------

    def start(self, *, interrupted: list[str] | None = None) -> None:
        """Start the backends and the dispatcher; `interrupted` jobs of a previous server
        are told to stop wherever they still run."""
        self._backends.start(interrupted=interrupted)
        self._slots = Slots(self._backends.capacity())
        self._dispatcher = threading.Thread(
            target=self._dispatch, name="psotrack-dispatch", daemon=True
        )
        self._dispatcher.start()

    def shutdown(self, *, reason: str = SERVER_STOPPED, timeout_s: float = 10.0) -> None:
        """Stop every live job (they end `failed` with `reason`) and the dispatcher."""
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
                self._publish_status(job.job_id)
            job.request_stop(reason)
        self._queue.put(None)
        deadline = time.monotonic() + timeout_s
        with self._lock:
            threads = list(self._threads.values())
        if self._dispatcher is not None:
            threads.append(self._dispatcher)
        for thread in threads:
            thread.join(max(0.0, deadline - time.monotonic()))
            if thread.is_alive():
                log.warning("%s did not stop within %.0f s", thread.name, timeout_s)
        self._backends.close()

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
    ) -> Job:
        """Queue a job on `entry`; raises InvalidRequestError for a window outside the frame,
        TooManyJobsError when `settings.max_live_jobs` jobs are live already.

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
        self._check_cap()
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
            start_frame=start_frame,
        )
        job = _LiveJob(
            job_id,
            entry,
            init_xywh,
            loop,
            ParamFeed(params),
            PlaybackGate(threading.Condition(), pace_fps=float(pace_fps), pause_after=pause_after),
            start_frame=start_frame,
            schedule={int(k): dict(v) for k, v in (schedule or {}).items()},
            detections_path=stored,
            detections_name=record.detections_name,
        )
        try:
            with self._lock:
                if self._closing:
                    raise ConflictError("the server is stopping; no new jobs")
                self._check_cap()
                self._store.add_job(record)
                self._live[job_id] = job
        except BaseException:
            if stored is not None:
                with contextlib.suppress(FileNotFoundError):
                    stored.unlink()
            raise
        self._queue.put(job_id)
        self._publish_status(job_id)
        return self.get(job_id)

    def _check_cap(self) -> None:
        """Stream jobs have their own cap (`--max-streams`, checked by server.streams)."""
        limit = self._settings.max_live_jobs
        live = sum(1 for job in self._live.values() if job.stream is None)
        if live >= limit:
            raise TooManyJobsError(
                f"{live} jobs are live (queued or running), the limit "
                f"(--max-jobs) is {limit}: wait for one to end or cancel one"
            )

    def submit_stream(
        self,
        job_id: str,
        entry: VideoEntry,
        run: StreamRun,
        *,
        preset: str = "default",
    ) -> Job:
        """Start a job over a live source (opened; `entry` describes it, `run` carries it
        and its rolling window). It runs at once, on no compute slot (it has no end and is
        read at the camera's pace), with the same statuses, events, retuning, gate and
        subscribers as every job. The caller checks the stream cap first."""
        params = run.feed.current
        now = utc_now()
        record = JobRecord(
            job_id=job_id,
            video_id=entry.video_id,
            video_name=entry.name,
            sample=None,
            status="running",
            preset=preset,
            params=params.to_dict(),
            init=None if run.init_xywh is None else [float(v) for v in run.init_xywh],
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
        job = _LiveJob(
            job_id,
            entry,
            run.init_xywh,
            False,
            ParamFeed(params),
            PlaybackGate(threading.Condition(), pace_fps=0.0, pause_after=None),
            stream=run,
        )
        job.started = True  # running from its record on: pause and step apply at once
        with self._lock:
            if self._closing:
                raise ConflictError("the server is stopping; no new jobs")
            self._store.add_job(record)
            self._live[job_id] = job
        self._backends.stream.attach(job_id, run)
        self._start_thread(job)
        return self.get(job_id)

    def streams_live(self) -> int:
        """Stream jobs running now (for the stream cap)."""
        with self._lock:
            return sum(1 for job in self._live.values() if job.stream is not None)

    def stream_frame(self, job_id: str, index: int) -> bytes:
        """Frame `index` of a running stream job as JPEG (the newest ones are kept)."""
        with self._lock:
            job = self._live.get(job_id)
        if job is None or job.stream is None:
            raise NotFoundError(
                f"no running stream job {job_id!r}: a stream's frames are kept only while it runs"
            )
        jpeg = job.stream.frames.get(index)
        if jpeg is None:
            oldest, newest = job.stream.frames.kept()
            kept = "none yet" if newest is None else f"frames {oldest} to {newest}"
            raise NotFoundError(
                f"frame {index} of stream job {job_id} is not kept (the newest are: {kept}; "
                "frames dropped for pacing have no picture)"
            )
        return jpeg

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

    def get(self, job_id: str) -> Job:
        record = self._store.get_job(job_id)
        if record is None:
            raise NotFoundError(f"no job with id {job_id!r}")
        return self._job(record)

    def list_jobs(self, status: str | None = None) -> list[Job]:
        return [self._job(r) for r in self._store.list_jobs(status)]

    def active_jobs(self) -> list[Job]:
        """Queued and running jobs, oldest first."""
        with self._lock:
            ids = list(self._live)
        jobs = []
        for job_id in ids:
            record = self._store.get_job(job_id)
            if record is not None and record.status not in FINAL_STATUSES:
                jobs.append(self._job(record))
        return sorted(jobs, key=lambda j: j.created_at)

    def cancel(self, job_id: str) -> Job:
        """Cancel a queued or running job; waits (up to settings.cancel_wait_s) for it to stop."""
        job = self._live_job(job_id, "cancel")
        if self._store.update_job(
            job_id, only_if_status=("queued",), status="cancelled", finished_at=utc_now()
        ):
            job.request_stop(_CANCELLED)
            self._forget(job)
            self._publish_status(job_id)
            return self.get(job_id)
        job.request_stop(_CANCELLED)
        if not _on_job_thread(job):
            job.finished.wait(self._settings.cancel_wait_s)
        return self.get(job_id)

    def results(self, job_id: str, since: int | None = None) -> dict[str, Any]:
        """The results document of an ended job. A running job gives its results so far
        (`complete: false`, `in_progress: true`), a looping one its latest complete pass, a
        stream its rolling window. `since`: only the frames numbered `since` or later."""
        record = self._store.get_job(job_id)
        if record is None:
            raise NotFoundError(f"no job with id {job_id!r}")
        with self._lock:
            live = self._live.get(job_id)
        if live is not None and live.stream is not None and record.status == "running":
            doc = live.stream.document(since=since)
            doc["in_progress"] = True
            return doc
        doc = self._results(record)
        if since is not None:
            doc = {**doc, "frames": [f for f in doc["frames"] if f["frame"] >= since]}
            doc["since"] = since
        return doc

    def _results(self, record: JobRecord) -> dict[str, Any]:
        job_id = record.job_id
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
        backend = job.backend
        if backend is not None:
            backend.retune(job_id, params.to_dict())
        self.events.publish(JobEvent("params", job_id, params=params.to_dict()))
        return params

    def pause(self, job_id: str, *, wait_s: float = 5.0) -> Job:
        """Hold a running job after its current frame; returns once it is held (or `wait_s`)."""
        job = self._running_job(job_id, "pause")
        job.gate.pause()
        self._switch(job)
        if not _on_job_thread(job):  # called from a frame callback: it cannot wait for itself
            job.gate.wait_parked(lambda: job.should_stop() or job.finished.is_set(), wait_s)
        self._publish_status(job_id)
        return self.get(job_id)

    def resume(self, job_id: str) -> Job:
        job = self._running_job(job_id, "resume")
        job.gate.resume()
        self._switch(job)
        self._publish_status(job_id)
        return self.get(job_id)

    def step(self, job_id: str, *, wait_s: float = 5.0) -> Job:
        """Let exactly one more frame through a paused job (pausing it if it was not), and
        return once that frame is done (or `wait_s`)."""
        job = self._running_job(job_id, "step")
        target = job.gate.step()
        self._switch(job)
        if not _on_job_thread(job):
            job.gate.wait_stepped(
                target, lambda: job.should_stop() or job.finished.is_set(), wait_s
            )
        self._publish_status(job_id)
        return self.get(job_id)

    def set_pace(self, job_id: str, pace_fps: float) -> Job:
        """Frames per second a live job is held to (0 = as fast as possible)."""
        if not 0 <= pace_fps <= 1000:
            raise InvalidRequestError(f"pace_fps must be in [0, 1000], got {pace_fps}")
        job = self._live_job(job_id, "pace")
        if self._backends.is_remote(job.backend):
            self._running_job(job_id, "pace")  # refused with the reason
        job.gate.set_pace(float(pace_fps))
        self._switch(job)
        self._store.update_job(job_id, pace_fps=float(pace_fps))
        self._publish_status(job_id)
        return self.get(job_id)

    def subscribe(self, job_id: str, callback: FrameCallback) -> Callable[[], None]:
        """Call `callback(update, frame_bgr)` after every frame (on the job's thread); returns
        the function that unsubscribes. While a job has subscribers its worker sends each
        frame's swarm traces and image, and waits for them to be called before the next
        frame. Keep callbacks cheap; their exceptions are logged."""
        job = self._live_job(job_id, "subscribe to")
        with self._lock:
            token = self._next_token
            self._next_token += 1
            first = not job.subscribers
            job.subscribers[token] = callback
        if first:
            self._switch(job, watch=True)

        def unsubscribe() -> None:
            with self._lock:
                job.subscribers.pop(token, None)
                last = not job.subscribers
            if last:
                self._switch(job, watch=False)

        return unsubscribe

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
        backend = job.backend
        if backend is not None and self._backends.is_remote(backend):
            raise ConflictError(
                f"cannot {action} job {job_id}: it runs on the {backend.name} executor; "
                "pause, step and pace apply to jobs on this machine (paced or looping jobs "
                "run here)"
            )
        return job

    def _switch(self, job: _LiveJob, *, watch: bool | None = None) -> None:
        backend = job.backend
        if backend is not None:
            self._backends.switch(backend, job.job_id, held=job.held, watch=watch)

    def _forget(self, job: _LiveJob) -> None:
        with self._lock:
            self._live.pop(job.job_id, None)
        job.finished.set()
        with job.cond:
            job.cond.notify_all()

    def _job(self, record: JobRecord) -> Job:
        with self._lock:
            job = self._live.get(record.job_id)
        if job is None:
            return Job(record)
        with job.cond:
            running = record.status == "running"
            live = LiveState(
                params=job.feed.current.to_dict(),
                pace_fps=job.gate.pace_fps,
                paused=running and job.gate.held,
                frames_done=job.frames_done if running else record.frames_done,
                fps=round(job.fps, 2) if running else record.fps,
                passes=job.passes if running else record.passes,
                runs_on=job.backend.name if running and job.backend is not None else None,
            )
        return Job(record, live)

    def _publish_status(self, job_id: str) -> None:
        if not self.events.active:
            return
        try:
            job = self.get(job_id)
        except NotFoundError:
            return
        self.events.publish(JobEvent("status", job_id, job=job))

    def _dispatch(self) -> None:
        """Take queued jobs in order, each once a compute slot is free, onto its own thread."""
        while True:
            job_id = self._queue.get()
            if job_id is None:
                return
            with self._lock:
                job = self._live.get(job_id)
            if job is None or job.should_stop():
                continue
            if not self._slots.acquire(resume=False, give_up=lambda: self._closing):
                return
            if job.should_stop():
                self._slots.release()
                continue
            job.holds_slot = True
            self._start_thread(job)

    def _start_thread(self, job: _LiveJob) -> None:
        kind = "stream" if job.stream is not None else "job"
        thread = threading.Thread(
            target=self._work, args=(job,), name=f"psotrack-{kind}-{job.job_id[:8]}", daemon=True
        )
        with self._lock:
            self._threads[job.job_id] = thread
        thread.start()

    def _work(self, job: _LiveJob) -> None:
        try:
            self._run(job)
        except Exception:  # the runner's own bug; the job still must not stay 'running'
            log.exception("job %s crashed the runner", job.job_id)
            self._store.update_job(
                job.job_id,
                status="failed",
                error="internal error in the job runner",
                finished_at=utc_now(),
            )
        finally:
            self._give_slot(job)
            with self._lock:
                self._threads.pop(job.job_id, None)
            self._forget(job)
            if job.stream is not None:
                self._backends.stream.forget(job.job_id)
            self._publish_status(job.job_id)

    def _run(self, job: _LiveJob) -> None:
        if job.stream is None and not self._store.update_job(
            job.job_id, only_if_status=("queued",), status="running", started_at=utc_now()
        ):
            return
        if job.stream is not None:
            backend: Executor = self._backends.stream
        else:
            backend = self._backends.choose(held=job.held, loop=job.loop)
        local = backend is not self._backends.remote
        job.started = True
        job.thread_id = threading.get_ident()
        doc: dict[str, Any] | None = None
        error: str | None = None
        try:
            detections_text = None
            if job.detections_path is not None:
                detections_text = _read_text(job.detections_path, job.detections_name)
            with job.cond:
                job.backend = backend
                params = job.feed.current
                if job.stream is None:
                    job.mirror = self._new_mirror(job, params)
                job.last_frame_at = time.monotonic()
                job.gate.released()
                spec = JobSpec(
                    job.job_id,
                    backend.video_ref(job.entry.path, job.entry.name),
                    params.to_dict(),
                    job.init_xywh,
                    detections_text=detections_text,
                    detections_name=job.detections_name,
                    start_frame=job.start_frame,
                    loop=job.loop,
                    schedule=dict(job.schedule),
                    every_frame=local,
                    gated=local and job.held,
                    watch=bool(job.subscribers),
                    poll_interval_s=0.0 if local else JobSpec.poll_interval_s,
                )
            self._publish_status(job.job_id)
            log.info("job %s started on %s (%s executor)", job.job_id, job.entry.name, backend.name)
            doc = backend.run(
                spec,
                lambda event: self._on_event(job, event),
                cancelled=job.should_stop,
                gate=lambda abort: self._hold(job, abort),
            )
        except (JobFailed, OSError, ValueError) as exc:
            error = str(exc) or type(exc).__name__
            log.warning("job %s failed: %s", job.job_id, error)
        finally:
            with job.cond:
                job.backend = None
        self._finish(job, doc, error)

    def _finish(self, job: _LiveJob, doc: dict[str, Any] | None, error: str | None) -> None:
        """The one place a job's outcome is decided: status, error text, results stored."""
        reason = job.stop_reason
        if error is None and doc is not None and not doc.get("complete", True) and reason is None:
            # The clip stopped decoding before its end (truncated or corrupt): the job
            # fails with the core's reason and keeps the frames tracked so far.
            error = str(doc.get("stopped_reason") or "the video ended early")
        if error is not None:
            status = "failed"
            if job.stream is None:  # the clip as the client knows it, not its server path
                error = error.replace(str(job.entry.path), job.entry.name)
        elif reason == _CANCELLED:
            status = "cancelled"
        elif reason is not None:
            status, error = "failed", reason
        else:
            status = "done"
        if doc is None and error is not None:
            doc = self._partial_document(job, stopped_reason=f"failed: {error}")
        # A job stopped before its first frame has no results (not an empty document).
        partial = doc is not None and not job.saved_complete and int(doc.get("frames_done", 0)) > 0
        if doc is not None and (status == "done" or partial):
            if status == "done" and job.loop:
                doc["passes"] = job.passes + 1
            self._store.save_results(job.job_id, doc)  # partial ones say complete: false
            if status == "done":
                job.passes += 1
        if doc is not None:
            tracked_to = job.start_frame + int(doc["frames_done"])
            job.frames_done = tracked_to if status == "done" else max(job.frames_done, tracked_to)
        fps = job.fps
        if doc is not None and job.gate.pace_fps == 0 and not job.loop:
            fps = float(doc.get("timing", {}).get("frames_per_second", job.fps))
        self._store.update_job(
            job.job_id,
            status=status,
            error=error,
            finished_at=utc_now(),
            frames_done=job.frames_done,
            fps=round(fps, 2),
            passes=job.passes,
            params=job.feed.current.to_dict(),
        )
        log.info(
            "job %s %s after %d frames%s",
            job.job_id,
            status,
            job.frames_done,
            f": {error}" if error else "",
        )

    def _new_mirror(self, job: _LiveJob, params: TrackerParams) -> ResultsBuilder:
        entry = job.entry
        info = {
            "name": entry.name,
            "frames": entry.frames,
            "width": entry.width,
            "height": entry.height,
            "fps": entry.fps,
        }
        return ResultsBuilder(info, params, job.init_xywh, start_frame=job.start_frame)

    def _on_event(self, job: _LiveJob, event: dict[str, Any]) -> None:
        """An event of the job's worker (on the job's thread)."""
        kind = event.get("type")
        if kind == "frame":
            self._on_frame(job, event)
        elif kind == "progress":  # Dask: the frames since the last event
            with job.cond:
                assert job.mirror is not None
                for record in event["frames"]:
                    job.mirror.add_record(record)
                    job.gate.frame_seen(int(record["frame"]))
                job.frames_done = job.start_frame + int(event["frames_done"])
                job.fps = float(event["fps"])
            self._flush_progress(job)
        elif kind == "view":  # Dask: a watched frame, the image as JPEG
            view = decode_view(event)
            if view is not None:
                self._call_subscribers(job, *view)
        elif kind == "params":
            with job.cond:
                if job.mirror is not None:  # (a stream's rolling window records its own)
                    job.mirror.add_change(int(event["frame"]), event["changed"])
            self.events.publish(
                JobEvent("applied", job.job_id, params=event["changed"], frame=int(event["frame"]))
            )
        elif kind == "pass":
            # Results first, then the count: a client that sees pass N can read its results.
            self._store.save_results(job.job_id, event["doc"])
            with job.cond:
                job.passes = int(event["passes"])
                job.saved_complete = True
                job.mirror = self._new_mirror(job, job.feed.current)
        elif kind == "started":
            with job.cond:
                job.attempts += 1
                job.worker_pid = event.get("pid")
                if job.attempts > 1:  # a retried attempt streams from the start again
                    job.mirror = self._new_mirror(job, job.feed.current)
                    job.frames_done = 0
            # A subscribe or pause between the spec and the backend's registration of the
            # job reached no worker: send the state as it is now.
            self._switch(job, watch=bool(job.subscribers))
            log.info(
                "job %s attempt %d on %s (pid %s)",
                job.job_id,
                job.attempts,
                event.get("worker") or event.get("host"),
                event.get("pid"),
            )

    def _on_frame(self, job: _LiveJob, event: dict[str, Any]) -> None:
        index = int(event["frame"])
        now = time.monotonic()
        with job.cond:
            if job.mirror is not None:  # (a stream's rolling window records its own)
                job.mirror.add_record({"frame": index, "tracks": event["tracks"]})
            elapsed = now - job.last_frame_at - job.gate.parked_s  # time held does not count
            job.last_frame_at, job.gate.parked_s = now, 0.0
            if elapsed > 0:
                rate = 1.0 / elapsed
                job.fps = (
                    rate if job.fps == 0 else (1 - _FPS_SMOOTHING) * job.fps + _FPS_SMOOTHING * rate
                )
            # A stream counts the frames it tracked (its numbers skip the ones it dropped).
            job.frames_done = int(event.get("frames_done", index + 1))
            job.gate.frame_seen(index)
        if "update" in event:
            self._call_subscribers(job, event["update"], event["image"])
        self._flush_progress(job)

    def _call_subscribers(self, job: _LiveJob, update: FrameUpdate, image: np.ndarray) -> None:
        with self._lock:
            subscribers = list(job.subscribers.values())
        for callback in subscribers:
            try:
                callback(update, image)
            except Exception:
                log.exception("frame subscriber of job %s failed", job.job_id)

    def _flush_progress(self, job: _LiveJob) -> None:
        now = time.monotonic()
        if now - job.last_flush >= self._settings.progress_flush_s:
            job.last_flush = now
            self._store.update_job(
                job.job_id, frames_done=job.frames_done, fps=round(job.fps, 2), passes=job.passes
            )

    def _hold(self, job: _LiveJob, abort: Callable[[], bool]) -> None:
        """After a frame the worker waits on: the gate, then a compute slot again if the
        wait gave it back (before queued jobs)."""

        def over() -> bool:
            return job.should_stop() or abort()

        job.gate.wait(over, lambda: self._give_slot(job))
        waited = time.monotonic()
        if not job.holds_slot and job.stream is None and not over():
            job.holds_slot = self._slots.acquire(resume=True, give_up=over)
        job.gate.released(time.monotonic() - waited)

    def _give_slot(self, job: _LiveJob) -> None:
        if job.holds_slot:
            job.holds_slot = False
            self._slots.release()

    def _partial_document(
        self, job: _LiveJob, *, stopped_reason: str | None = None
    ) -> dict[str, Any] | None:
        """The results so far of the current pass, or None before its first frame."""
        if job.stream is not None:
            doc = job.stream.document(stopped_reason=stopped_reason)
            return doc if doc["frames_done"] else None
        with job.cond:
            if job.mirror is None or not job.mirror.frames:
                return None
            snapshot = job.mirror.snapshot(stopped_reason=stopped_reason)
        return snapshot.to_dict()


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

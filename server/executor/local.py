"""The embedded local executor: every job in its own child process, no extra services.

A shared pool (`concurrent.futures.ProcessPoolExecutor`) turns every job into
`BrokenProcessPool` once one worker dies; here a job's process is its own, so a crash
(SIGKILL, a segfaulting decoder) ends that job only, which is retried up to `max_attempts`
with the same seed (identical results: the frames its parameter changes applied from are
replayed) or fails with the reason.

Children come from a `forkserver` that has the core imported, so a job starts in tens of
milliseconds; it runs with one BLAS thread per process (`server.executor.child_env`) and,
given `address_space_bytes`, under that RLIMIT_AS: an allocation refused there (MemoryError,
or OpenCV's "insufficient memory") fails the job with a message naming the limit. The
parent talks to each child over one duplex pipe: control (cancel, parameter changes) down,
events (started, progress, applied changes) and the results document up. A cancelled child
that does not stop within `cancel_grace_s` is killed.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import resource
import signal
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

from ..allocator import keep_freed_memory
from .spec import EventCallback, GateCallback, JobFailed, JobSpec, VideoRef
from .worker import execute

log = logging.getLogger(__name__)

_POLL_S = 0.05


@dataclass(eq=False)
class _JobState:
    cancel: bool = False
    rev: int = 0
    retunes: list[tuple[int, dict[str, Any]]] = field(default_factory=list)
    applied: dict[int, int] = field(default_factory=dict)
    watch: bool = False
    gated: bool = False
    conn: Connection | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)
    cancelled_at: float | None = None
    result: dict[str, Any] | None = None

    def send(self, *messages: tuple[Any, ...]) -> None:
        """Send to the child (any thread); nothing when it is gone (the run loop notices)."""
        with self.lock:
            if self.conn is not None:
                with contextlib.suppress(OSError):
                    for message in messages:
                        self.conn.send(message)

    def send_control(self) -> None:
        with self.lock:
            control = ("control", self.cancel, list(self.retunes))
            watch, gated = ("watch", self.watch), ("gate", self.gated)
        self.send(control, watch, gated)


class _PipeControl:
    """The child's side of the pipe (see `server.executor.spec.WorkerControl`).

    Messages down: ("control", cancel, retunes), ("watch", on), ("gate", on), ("go",). A gated
    child sends each frame with `wait: true` and reads on until "go" (or a cancel)."""

    def __init__(self, conn: Connection, applied: dict[int, int], spec: JobSpec) -> None:
        self._conn = conn
        self._applied = applied
        self._cancel = False
        self._retunes: list[tuple[int, dict[str, Any]]] = []
        self._watch = spec.watch
        self._gated = spec.gated

    def _handle(self, message: tuple[Any, ...]) -> bool:
        """Apply one message; True for "go"."""
        kind = message[0]
        if kind == "control":
            self._cancel, self._retunes = message[1], message[2]
        elif kind == "watch":
            self._watch = bool(message[1])
        elif kind == "gate":
            self._gated = bool(message[1])
        return kind == "go"

    def _drain(self) -> None:
        while self._conn.poll(0):
            self._handle(self._conn.recv())  # a late "go" (gate lifted meanwhile) is moot

    def poll(self) -> tuple[bool, list[tuple[int, dict[str, Any]]]]:
        self._drain()
        return self._cancel, self._retunes

    def applied_before(self) -> dict[int, int]:
        return dict(self._applied)

    def record_applied(self, rev: int, frame: int) -> None:
        self._conn.send(("applied", rev, frame))

    def emit(self, event: dict[str, Any]) -> None:
        self._conn.send(("event", event))

    def watching(self) -> bool:
        return self._watch

    def frame_done(self, event: dict[str, Any]) -> None:
        self._drain()
        wait = self._gated and not self._cancel
        if not event and not wait:
            return  # the frame went out in a progress batch and nothing holds the job
        self._conn.send(("frame", {**event, "wait": wait}))
        while wait and not self._cancel:
            if self._handle(self._conn.recv()):
                return


def _child_main(
    spec: JobSpec, conn: Connection, applied: dict[int, int], address_space_bytes: int
) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the parent, which cancels
    keep_freed_memory()  # a job's process tracks: the per-frame arrays reuse freed memory
    limit = memory_limit_text(address_space_bytes)  # made before the limit, which may be tight
    if address_space_bytes:
        resource.setrlimit(resource.RLIMIT_AS, (address_space_bytes, address_space_bytes))
    control = _PipeControl(conn, applied, spec)
    try:
        doc = execute(spec, control)
    except Exception as error:
        if address_space_bytes and _out_of_memory(error):
            frame = _failed_at(error)
            at = "" if frame is None else f" at frame {frame}"
            conn.send(("error", f"the job ran out of memory{at}: {limit}"))
        else:
            text = str(error) or type(error).__name__
            if address_space_bytes and _near(address_space_bytes):
                text += f" (the job's process came near its memory limit: {limit})"
            conn.send(("error", text))
    else:
        reason = doc.get("stopped_reason")
        if address_space_bytes and reason and reason != "stopped" and _near(address_space_bytes):
            # FFmpeg reports an allocation it was refused as a frame that does not decode.
            doc["stopped_reason"] = (
                f"{reason} (the job's process came near its memory limit: {limit})"
            )
        conn.send(("done", doc))
    finally:
        conn.close()


def memory_limit_text(address_space_bytes: int) -> str:
    """How a failure names the job's memory limit."""
    mib = address_space_bytes / 2**20
    return f"its process is limited to {mib:.0f} MiB of address space (--job-memory-mb)"


def _out_of_memory(error: BaseException | None) -> bool:
    """MemoryError (numpy's too), or cv2.error for an allocation refused, anywhere in the
    chain of causes (the core wraps a tracker's error in TrackingError)."""
    while error is not None:
        text = str(error).lower()
        if isinstance(error, MemoryError) or "insufficient memory" in text or "alloc" in text:
            return True
        error = error.__cause__
    return False


def _failed_at(error: BaseException) -> int | None:
    """The frame a TrackingError stopped at (its partial document says how far it got)."""
    doc = getattr(error, "partial_results", None)
    if isinstance(doc, dict) and isinstance(doc.get("frames_done"), int):
        return int(doc.get("start_frame", 0) or 0) + int(doc["frames_done"])
    return None


def _near(address_space_bytes: int) -> bool:
    """Whether this process's peak address space came within a quarter of its limit."""
    try:
        with open("/proc/self/status") as handle:
            for line in handle:
                if line.startswith("VmPeak:"):
                    return int(line.split()[1]) * 1024 > 0.75 * address_space_bytes
    except (OSError, ValueError, IndexError):
        pass
    return False


def _death(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        why = " (a crash in native code)" if name in ("SIGSEGV", "SIGBUS", "SIGILL") else ""
        return f"the job's process died of {name}{why}"
    return f"the job's process died (exit code {exitcode})"


class LocalExecutor:
    """Runs each job in a child process of this one; `workers` jobs at a time."""

    name = "local"

    def __init__(
        self,
        *,
        workers: int = 2,
        max_attempts: int = 1,
        cancel_grace_s: float = 2.0,
        address_space_bytes: int = 0,
    ) -> None:
        """`address_space_bytes`: RLIMIT_AS of each job's process (0: none)."""
        if workers < 1 or max_attempts < 1:
            raise ValueError(
                f"workers and max_attempts must be >= 1, got {workers}, {max_attempts}"
            )
        self.workers = workers
        self.max_attempts = max_attempts
        self.cancel_grace_s = cancel_grace_s
        self.address_space_bytes = address_space_bytes
        self._jobs: dict[str, _JobState] = {}
        self._lock = threading.Lock()
        self._ctx: Any = None

    def start(self) -> None:
        methods = multiprocessing.get_all_start_methods()
        self._ctx = multiprocessing.get_context(
            "forkserver" if "forkserver" in methods else "spawn"
        )
        if "forkserver" in methods:
            # The environment module before numpy is imported (see its docstring).
            self._ctx.set_forkserver_preload(
                [
                    "server.executor.child_env",
                    "cv2",
                    "numpy",
                    "core.frames",
                    "server.executor.worker",
                ]
            )

    def capacity(self) -> int:
        return self.workers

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
        """`gate(abort)` is called (on this thread) after each frame the child sent with
        `wait: true` and returns when the next frame may go; `abort()` turns true when the
        child died meanwhile."""
        if self._ctx is None:
            self.start()
        state = _JobState(watch=spec.watch, gated=spec.gated)
        with self._lock:
            self._jobs[spec.job_id] = state
        if cancelled():
            state.cancel = True
        lost = "the job's process did not start"
        try:
            for attempt in range(1, self.max_attempts + 1):
                died = self._attempt(spec, state, on_event, gate)
                if died is None:
                    assert state.result is not None
                    return state.result
                lost = died
                if state.cancel:
                    raise JobFailed("cancelled; " + lost)
                log.warning(
                    "job %s attempt %d/%d: %s", spec.job_id, attempt, self.max_attempts, lost
                )
            if self.max_attempts > 1:
                lost = f"{lost} on all {self.max_attempts} attempts"
            raise JobFailed(lost, worker_lost=True)
        finally:
            with self._lock:
                self._jobs.pop(spec.job_id, None)

    def _attempt(
        self,
        spec: JobSpec,
        state: _JobState,
        on_event: EventCallback,
        gate: GateCallback | None,
    ) -> str | None:
        """One child process; None when it returned a document (in state.result), else why it
        died."""
        parent, child = self._ctx.Pipe(duplex=True)
        process = self._ctx.Process(
            target=_child_main,
            args=(spec, child, dict(state.applied), self.address_space_bytes),
            name=f"psotrack-job-{spec.job_id[:8]}",
            daemon=True,
        )
        process.start()
        child.close()
        with state.lock:
            state.conn = parent
        state.send_control()
        try:
            while True:
                if state.cancel and state.cancelled_at is None:
                    state.cancelled_at = time.monotonic()
                if (
                    state.cancelled_at is not None
                    and process.is_alive()
                    and time.monotonic() - state.cancelled_at > self.cancel_grace_s
                ):
                    log.warning(
                        "job %s did not stop within %.1f s of its cancel: killed",
                        spec.job_id,
                        self.cancel_grace_s,
                    )
                    process.kill()
                try:
                    ready = parent.poll(_POLL_S)
                    message = parent.recv() if ready else None
                except (EOFError, OSError):
                    process.join(5)
                    return self._death(process.exitcode, state)
                if message is None:
                    if not process.is_alive() and not parent.poll(0):
                        process.join(1)
                        return self._death(process.exitcode, state)
                    continue
                kind = message[0]
                if kind == "frame":
                    if "type" in message[1]:
                        on_event(message[1])
                    if message[1].get("wait"):
                        if gate is not None:
                            gate(lambda: not process.is_alive())
                        state.send(("go",))
                elif kind == "event":
                    on_event(message[1])
                elif kind == "applied":
                    state.applied[message[1]] = message[2]
                elif kind == "done":
                    state.result = message[1]
                    return None
                elif kind == "error":
                    raise JobFailed(message[1])
        finally:
            with state.lock:
                state.conn = None
            parent.close()
            process.join(2)
            if process.is_alive():
                process.kill()
                process.join(2)

    def _death(self, exitcode: int | None, state: _JobState) -> str:
        why = _death(exitcode)
        if self.address_space_bytes and not state.cancel:
            # An allocation refused in native code can end in abort() rather than MemoryError.
            why += f"; {memory_limit_text(self.address_space_bytes)}"
        return why

    def cancel(self, job_id: str) -> None:
        with self._lock:
            state = self._jobs.get(job_id)
        if state is not None:
            state.cancel = True
            state.send_control()

    def retune(self, job_id: str, params: Mapping[str, Any]) -> None:
        with self._lock:
            state = self._jobs.get(job_id)
        if state is None:
            return
        with state.lock:
            state.rev += 1
            state.retunes.append((state.rev, dict(params)))
        state.send_control()

    def watch(self, job_id: str, on: bool) -> None:
        """Send (or stop sending) what a viewer draws with every frame of `job_id`."""
        with self._lock:
            state = self._jobs.get(job_id)
        if state is not None:
            state.watch = on
            state.send(("watch", on))

    def set_gated(self, job_id: str, on: bool) -> None:
        """Hold `job_id` after each frame until its gate lets it go (pause, step, pace)."""
        with self._lock:
            state = self._jobs.get(job_id)
        if state is not None:
            state.gated = on
            state.send(("gate", on))

    def cancel_orphans(self, job_ids: list[str]) -> None:
        """Children die with the server (daemon processes): nothing is left to stop."""

    def close(self) -> None:
        for job_id in list(self._jobs):
            self.cancel(job_id)

"""The backends jobs run on: this machine (each job in its own child process,
`server.executor.local`) always, a remote engine (Dask) when `--engine` names one, and the
stream engine for jobs over live sources (`server.executor.stream`, in the server)."""

from __future__ import annotations

from ..executor import make_executor
from ..executor.local import LocalExecutor
from ..executor.spec import Executor
from ..executor.stream import StreamExecutor
from ..settings import Settings


class Backends:
    """Chooses a job's backend and carries the gate and watch switches to it."""

    def __init__(self, settings: Settings, remote: Executor | None = None) -> None:
        self._settings = settings
        # A local job's process that dies fails the job: a native crash would only repeat.
        self.local = LocalExecutor(
            workers=settings.workers,
            max_attempts=1,
            address_space_bytes=settings.job_address_space_bytes,
        )
        self.stream = StreamExecutor()
        self.remote = remote
        if remote is None and settings.engine != "local":
            self.remote = make_executor(
                settings.engine,
                workers=settings.workers,
                max_attempts=settings.max_attempts,
                shared_dir=None if settings.shared_dir is None else str(settings.shared_dir),
                inline_max_bytes=settings.inline_video_max_bytes,
            )

    def start(self, *, interrupted: list[str] | None = None) -> None:
        """Start them; `interrupted` jobs of a previous server are told to stop wherever
        they still run."""
        self.local.start()
        if self.remote is not None:
            self.remote.start()
            if interrupted:
                self.remote.cancel_orphans(interrupted)

    def capacity(self) -> int:
        """Jobs that compute at once: `--workers`, or the remote engine's threads if more."""
        workers = self._settings.workers
        return workers if self.remote is None else max(workers, self.remote.capacity())

    def choose(self, *, held: bool, loop: bool) -> Executor:
        """The remote engine for jobs that are never held between frames (nor loop); this
        machine for the others (the viewer's, paced, paused and replays)."""
        if self.remote is not None and not held and not loop:
            return self.remote
        return self.local

    def is_remote(self, backend: Executor | None) -> bool:
        return backend is not None and backend is self.remote

    @staticmethod
    def switch(backend: Executor, job_id: str, *, held: bool, watch: bool | None) -> None:
        """Tell a running job's worker whether to wait after each frame for the gate, and
        (unless None) whether to send what a viewer draws."""
        if watch is not None:
            backend.watch(job_id, watch)
        if isinstance(backend, (LocalExecutor, StreamExecutor)):
            backend.set_gated(job_id, held)

    def close(self) -> None:
        self.stream.close()
        self.local.close()
        if self.remote is not None:
            self.remote.close()

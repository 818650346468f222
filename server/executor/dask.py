"""The Dask executor: jobs run on a Dask distributed cluster (the `dask` extra).

`DaskExecutor(None)` starts a `LocalCluster` of `workers` single-threaded worker processes on
127.0.0.1 (no dashboard); `DaskExecutor("tcp://HOST:PORT")` joins a running scheduler as a
client. The queue and the store stay in the server: a worker receives a `JobSpec` and
returns the results document.

Per job, on the scheduler:

* `Variable("psotrack-ctl-<job>")`, written by the server only: `{"cancel", "retunes"}`. The
  worker polls it between frames (every `poll_interval_s`, ~0.8 ms a read): Dask cannot
  interrupt a running task, so cancelling is cooperative.
* `Variable("psotrack-applied-<job>")`, written by the worker only: the frame each change
  applied from, replayed by a retried attempt (identical results for the same seed).
* progress and start events go through one topic (`log_event` -> `subscribe_topic`),
  throttled to `1 / progress_interval_s` per job.

A worker killed mid-job: the scheduler re-runs the task on another worker until
`distributed.scheduler.allowed-failures` (= max_attempts - 1, set here for a LocalCluster; a
remote scheduler uses its own configuration), then `KilledWorker` -> JobFailed.

The nanny's default `MALLOC_TRIM_THRESHOLD_=65536` halves this per-frame numpy workload's
speed; it is unset for the workers of a LocalCluster here, and remote `dask worker`s need
`DASK_CONFIG` pointing at a YAML file with
`distributed: {nanny: {pre-spawn-environ: {MALLOC_TRIM_THRESHOLD_: null}}}`.
"""

from __future__ import annotations

import asyncio
import inspect
import logging
import os
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from .spec import EventCallback, GateCallback, JobFailed, JobSpec, VideoRef
from .worker import execute

log = logging.getLogger(__name__)

TOPIC = "psotrack"
_CTL = "psotrack-ctl-"
_APPLIED = "psotrack-applied-"
# A control Variable that cannot be read for this long means the server forgot the job.
_CTL_TIMEOUT_S = 10.0


class EngineError(RuntimeError):
    """The Dask engine cannot be started or reached."""


def worker_config(max_attempts: int) -> dict[str, Any]:
    """The Dask configuration psotrack needs (see the module docstring)."""
    return {
        "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
        "distributed.scheduler.allowed-failures": max(0, max_attempts - 1),
    }


# Worker side --------------------------------------------------------------------------------


class _DaskControl:
    """`server.executor.spec.WorkerControl` over the job's two Variables and the event topic."""

    def __init__(self, job_id: str) -> None:
        from distributed import Variable, get_worker

        self._job_id = job_id
        self._worker = get_worker()
        self._key = self._worker.get_current_task()
        self._ctl = Variable(_CTL + job_id)
        self._applied_var = Variable(_APPLIED + job_id)
        self._applied: list[list[int]] = []
        self._watch = False

    def _forgotten(self) -> bool:
        """True when the scheduler no longer wants this task: its client (the server) went
        away or cancelled the future. Dask would let the task compute on regardless."""
        task = self._worker.state.tasks.get(self._key)
        return task is None or task.state in ("cancelled", "released", "forgotten")

    def poll(self) -> tuple[bool, list[tuple[int, dict[str, Any]]]]:
        if self._forgotten():
            log.warning(
                "job %s: the scheduler released this task (server gone?); stopping", self._job_id
            )
            return True, []
        try:
            state = self._ctl.get(timeout=_CTL_TIMEOUT_S)
        except TimeoutError:
            log.warning("job %s: no control variable: the server forgot it; stopping", self._job_id)
            return True, []
        self._watch = bool(state.get("watch", False))
        return bool(state["cancel"]), [(int(rev), params) for rev, params in state["retunes"]]

    def applied_before(self) -> dict[int, int]:
        try:
            pairs = self._applied_var.get(timeout=_CTL_TIMEOUT_S)
        except TimeoutError:
            pairs = []
        self._applied = [list(p) for p in pairs]
        return {int(rev): int(frame) for rev, frame in pairs}

    def record_applied(self, rev: int, frame: int) -> None:
        self._applied.append([rev, frame])
        self._applied_var.set(list(self._applied))

    def watching(self) -> bool:
        return self._watch

    def frame_done(self, event: dict[str, Any]) -> None:
        """Dask jobs are never held between frames (pause and pace need a local job)."""

    def emit(self, event: dict[str, Any]) -> None:
        if event.get("type") == "started":
            event = {**event, "worker": self._worker.address}
        self._worker.log_event(TOPIC, event)


def run_dask_task(spec: JobSpec) -> dict[str, Any]:
    """The task every job is on a Dask worker."""
    return execute(spec, _DaskControl(spec.job_id))


# Server side --------------------------------------------------------------------------------


class DaskExecutor:
    """Runs jobs on a Dask cluster: a LocalCluster of `workers` processes (address None) or
    the scheduler at `address`."""

    name = "dask"

    def __init__(
        self,
        address: str | None = None,
        *,
        workers: int = 2,
        max_attempts: int = 3,
        shared_dir: str | os.PathLike[str] | None = None,
        inline_max_bytes: int = 64 * 1024 * 1024,
        connect_timeout_s: float = 10.0,
        config: Mapping[str, Any] | None = None,
    ) -> None:
        self.address = address
        self.workers = workers
        self.max_attempts = max_attempts
        self.shared_dir = None if shared_dir is None else Path(shared_dir).resolve()
        self.inline_max_bytes = inline_max_bytes
        self.connect_timeout_s = connect_timeout_s
        self.config = dict(config or {})  # more Dask configuration, over `worker_config`
        self.cluster: Any = None
        self.client: Any = None
        self._handlers: dict[str, EventCallback] = {}
        self._ctl: dict[str, dict[str, Any]] = {}
        self._lock = threading.Lock()

    # Lifecycle ------------------------------------------------------------------------------

    def start(self) -> None:
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError as error:
            raise EngineError(
                "the Dask engine needs the dask extra: pip install 'psotrack[dask]'"
            ) from error
        dask.config.set({**worker_config(self.max_attempts), **self.config})
        try:
            if self.address is None:
                self.cluster = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    # no dashboard; its bare HTTP server on a free port
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                )
                self.client = Client(self.cluster)
            else:
                self.client = Client(self.address, timeout=self.connect_timeout_s)
        except (OSError, TimeoutError) as error:
            self.close()
            raise EngineError(
                f"cannot reach the Dask scheduler at {self.address}: {error}"
            ) from error
        if self.address is not None:
            self._check_versions()
        self.client.subscribe_topic(TOPIC, self._on_topic)
        log.info(
            "dask engine %s: %d worker thread(s)", self.client.scheduler.address, self.capacity()
        )

    def _check_versions(self) -> None:
        try:
            self.client.get_versions(
                check=True, packages=["psotrack", "numpy", "opencv-contrib-python-headless"]
            )
        except ValueError as error:
            self.close()
            raise EngineError(
                f"the Dask workers run other versions than this server: {error}"
            ) from error

    def capacity(self) -> int:
        if self.client is None:
            return self.workers
        return max(1, sum(self.client.nthreads().values()))

    def close(self) -> None:
        if self.client is not None:
            for job_id in list(self._ctl):
                self.cancel(job_id)
            try:
                self.client.close()
            except Exception:
                log.exception("closing the Dask client failed")
            self.client = None
        if self.cluster is not None:
            try:
                self.cluster.close()
            except Exception:
                log.exception("closing the LocalCluster failed")
            self.cluster = None

    # Jobs -----------------------------------------------------------------------------------

    def video_ref(self, path: str | os.PathLike[str], name: str) -> VideoRef:
        """The clip as workers reach it: its path when they share this machine's files (a
        LocalCluster, or a file under `shared_dir`), else its bytes up to `inline_max_bytes`."""
        resolved = Path(path).resolve()
        if self.address is None or (
            self.shared_dir is not None and resolved.is_relative_to(self.shared_dir)
        ):
            return VideoRef(name=name, path=str(resolved))
        size = resolved.stat().st_size
        if size <= self.inline_max_bytes:
            return VideoRef(name=name, data=resolved.read_bytes(), suffix=resolved.suffix or ".mp4")
        where = (
            f"not under the shared storage {self.shared_dir}"
            if self.shared_dir
            else "no shared storage is configured (--shared-dir)"
        )
        raise JobFailed(
            f"{name} is {size / 2**20:.1f} MiB, above the {self.inline_max_bytes / 2**20:.1f} MiB "
            f"sent with a job, and {where}: put the clips (or --data-dir) on storage every "
            "worker mounts at the same path and name it with --shared-dir"
        )

    def run(
        self,
        spec: JobSpec,
        on_event: EventCallback,
        *,
        cancelled: Callable[[], bool] = lambda: False,
        gate: GateCallback | None = None,
    ) -> dict[str, Any]:
        """`gate` is not used: a Dask job is never held (`spec.gated` must be false)."""
        from distributed import KilledWorker, Variable

        client = self.client
        if client is None:
            raise JobFailed("the Dask engine is not running")
        ctl: dict[str, Any] = {"cancel": False, "retunes": [], "watch": spec.watch}
        with self._lock:
            self._ctl[spec.job_id] = ctl
            self._handlers[spec.job_id] = on_event
        if cancelled():
            ctl["cancel"] = True
        ctl_var, applied_var = (
            Variable(_CTL + spec.job_id, client=client),
            Variable(_APPLIED + spec.job_id, client=client),
        )
        try:
            applied_var.set([])
            self._publish(spec.job_id)
            future = client.submit(
                run_dask_task, spec, key=f"psotrack-job-{spec.job_id}", pure=False
            )
            try:
                return future.result()
            except KilledWorker as error:
                raise JobFailed(
                    f"worker lost: every worker that ran this job died "
                    f"({self.max_attempts} attempt(s) allowed): {error}",
                    worker_lost=True,
                ) from None
            except JobFailed:
                raise
            except Exception as error:
                raise JobFailed(str(error) or type(error).__name__) from None
            finally:
                future.release()
        finally:
            with self._lock:
                self._ctl.pop(spec.job_id, None)
                self._handlers.pop(spec.job_id, None)
            for var in (ctl_var, applied_var):
                try:
                    var.delete()
                except Exception:
                    log.debug("deleting a control variable failed", exc_info=True)

    def _publish(self, job_id: str) -> None:
        from distributed import Variable

        with self._lock:
            state = self._ctl.get(job_id)
            value = (
                None
                if state is None
                else {
                    "cancel": state["cancel"],
                    "retunes": list(state["retunes"]),
                    "watch": state["watch"],
                }
            )
        if value is not None and self.client is not None:
            done = Variable(_CTL + job_id, client=self.client).set(value)
            if inspect.isawaitable(done):  # called on the client's loop (an event handler)
                asyncio.ensure_future(done)

    def cancel(self, job_id: str) -> None:
        with self._lock:
            state = self._ctl.get(job_id)
            if state is None:
                return
            state["cancel"] = True
        self._publish(job_id)

    def retune(self, job_id: str, params: Mapping[str, Any]) -> None:
        with self._lock:
            state = self._ctl.get(job_id)
            if state is None:
                return
            state["retunes"].append([len(state["retunes"]) + 1, dict(params)])
        self._publish(job_id)

    def watch(self, job_id: str, on: bool) -> None:
        """Have the worker send each frame's update and image (`view` events) or stop."""
        with self._lock:
            state = self._ctl.get(job_id)
            if state is None:
                return
            state["watch"] = on
        self._publish(job_id)

    def cancel_orphans(self, job_ids: list[str]) -> None:
        """Stop attempts a previous server left running on the cluster (they poll the flag)."""
        from distributed import Variable

        for job_id in job_ids:
            Variable(_CTL + job_id, client=self.client).set({"cancel": True, "retunes": []})

    def _on_topic(self, event: tuple[float, Any]) -> None:
        _, message = event
        if not isinstance(message, dict):
            return
        with self._lock:
            handler = self._handlers.get(str(message.get("job_id")))
        if handler is not None:
            try:
                handler(message)
            except Exception:
                log.exception("event handler of job %s failed", message.get("job_id"))

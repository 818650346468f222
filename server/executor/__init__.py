"""Where jobs run: the engines (executors), each running `worker.execute(spec, control)`
in the job's own process, and the factory.

* `spec`: the job spec, the control channel and the engine interface (no engine imports);
* `worker`: the worker-side loop (core + spec only: what a job's process imports);
* `local`: `LocalExecutor`, every job in its own child process of the server (the default);
* `dask`: `DaskExecutor`, the jobs on a Dask cluster (`--engine dask` starts a LocalCluster
  on 127.0.0.1, `--engine tcp://HOST:PORT` joins a running scheduler);
* `child_env`: imported first by the local forkserver (one BLAS thread per job process).

The modules import each other one way only (spec <- worker <- local, dask); this module
imports nothing at its top (the engines lazily in `make_executor`), so that `child_env` runs
before numpy is imported, and no engine needs the job runner or the app.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .spec import Executor


def make_executor(
    engine: str,
    *,
    workers: int,
    max_attempts: int,
    shared_dir: str | None = None,
    inline_max_bytes: int = 64 * 1024 * 1024,
) -> Executor:
    """The executor for `engine`: 'local', 'dask' (a LocalCluster on 127.0.0.1) or a
    scheduler address ('tcp://HOST:PORT', 'tls://HOST:PORT')."""
    if engine == "local":
        from .local import LocalExecutor

        return LocalExecutor(workers=workers, max_attempts=max_attempts)
    from .dask import DaskExecutor

    return DaskExecutor(
        None if engine == "dask" else engine,
        workers=workers,
        max_attempts=max_attempts,
        shared_dir=shared_dir,
        inline_max_bytes=inline_max_bytes,
    )

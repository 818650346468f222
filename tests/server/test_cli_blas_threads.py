"""`psotrack track` puts numpy's OpenBLAS on one thread before numpy loads (its idle threads
spin for CPU time the tracker's tiny products never use), unless the environment chose."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

# Asks for one BLAS thread as `psotrack track` does, then loads numpy and counts the process's
# threads (Linux: one entry per thread in /proc/self/task).
_COUNT = r"""
import os
from server.cli import _one_blas_thread
_one_blas_thread()
import numpy
print(os.environ.get("OPENBLAS_NUM_THREADS"), len(os.listdir("/proc/self/task")))
"""


def _run(env: dict[str, str]) -> list[str]:
    done = subprocess.run(
        [sys.executable, "-c", _COUNT], capture_output=True, text=True, env=env, check=True
    )
    return done.stdout.split()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts threads in /proc")
def test_track_loads_numpy_without_blas_threads() -> None:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    setting, threads = _run(env)
    assert setting == "1"
    assert threads == "1"  # the main thread only: no OpenBLAS worker was started


def test_a_chosen_blas_thread_count_is_kept() -> None:
    setting, _ = _run({**os.environ, "OPENBLAS_NUM_THREADS": "2"})
    assert setting == "2"

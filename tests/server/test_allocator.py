"""server.allocator: a tracking process reuses freed megabyte arrays instead of faulting in
fresh pages for each (what every frame's integral images did)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

# Allocates and frees a 1.2 MB array 200 times (a search region's 9-bin orientation integrals
# are that size) and prints the page faults it took.
_CHURN = r"""
import resource, sys
import numpy as np
if sys.argv[1] == "keep":
    from server.allocator import keep_freed_memory
    assert keep_freed_memory()
np.zeros((186, 182, 9), np.float32)[:] = 1.0
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(200):
    a = np.empty((186, 182, 9), np.float32)
    a[:] = 1.0
    b = np.empty((187, 183, 9), np.float32)
    b[:] = 2.0
    del a, b
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(mode: str) -> int:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    out = subprocess.run(
        [sys.executable, "-c", _CHURN, mode], check=True, capture_output=True, text=True, env=env
    )
    return int(out.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_freed_arrays_are_reused_without_new_page_faults() -> None:
    kept = _faults("keep")
    default = _faults("default")
    # 200 rounds of two 1.2 MB arrays are 117,000 pages when each comes fresh.
    assert kept < 1_000, kept
    assert default > 10 * max(kept, 100), (default, kept)

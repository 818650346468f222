"""glibc's allocator set up for a tracking process: freed arrays are kept for reuse.

Every frame's search allocates and frees a few arrays of about a megabyte (the integral images
of its search region). glibc serves a block above its mmap threshold (128 KiB at start, raised
as such blocks are freed) from fresh pages, and gives the top of its heap back once twice
that is free, so each frame paid for new zeroed pages: on the 640x480 samples the `default`
preset took 1,000 page faults a frame, a fifth of the process's CPU time. Fixed thresholds
keep the freed blocks in the heap. Called by `psotrack track`, `psotrack eval` and each job's
process; a process whose environment already sets glibc's MALLOC_* tunables is left as it is.
"""

from __future__ import annotations

import ctypes
import os
import sys

M_TRIM_THRESHOLD = -1  # glibc's mallopt parameters (malloc.h)
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024  # glibc's largest allowed value on 64-bit
TRIM_THRESHOLD_BYTES = 256 * 1024 * 1024


def keep_freed_memory() -> bool:
    """Blocks under 32 MiB come from the heap, and up to 256 MiB freed stays there. True when
    set; False off glibc (musl's mallopt does nothing) or when the environment chose."""
    if not sys.platform.startswith("linux") or any(
        name.startswith("MALLOC_") and name.endswith("_") for name in os.environ
    ):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    return bool(
        mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
        and mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
    )

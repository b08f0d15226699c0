"""Keep the host memory a training step frees inside the process (glibc's malloc), for the next step.

A training step on the CPU allocates its activations afresh: at the demo's 240 s about 2.5 GB,
many blocks of tens of MB. glibc serves blocks above its mmap threshold with fresh ``mmap`` calls
and returns the top of the heap to the system past its trim threshold, so every step faults its
pages in again (2.4 million minor faults in 5 steps of 128 windows at 240 s on the demo model).
:func:`keep_freed_memory` raises both thresholds: blocks up to 1 GiB come from the heap and freed
memory stays there. Measured on the AMD EPYC (AVX-512) of 2026-12-24, demo model, batch 128, 2
threads: 240 s 55 -> 67 windows/s (minor faults 2.4 M -> 0.96 M), 60 s about 1.05x; the peak RSS
is the same and the process keeps it until it exits. The numbers a step computes do not change.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

M_TRIM_THRESHOLD = -1
"""glibc's ``mallopt`` parameter: free memory at the heap's top kept before it is returned [bytes]."""
M_MMAP_THRESHOLD = -3
"""glibc's ``mallopt`` parameter: blocks at least this large are served by their own ``mmap`` [bytes]."""
MMAP_THRESHOLD_BYTES = 1 << 30
TRIM_THRESHOLD_BYTES = 2**31 - 1  # mallopt takes a C int


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds for this process; True where it applied (Linux with glibc).

    Idempotent; elsewhere (macOS, musl, Windows) nothing changes and False is returned.
    """
    if not sys.platform.startswith("linux"):
        return False
    name = ctypes.util.find_library("c") or "libc.so.6"
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(
        mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
    )

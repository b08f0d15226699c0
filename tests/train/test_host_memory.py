"""Keeping freed host memory: after keep_freed_memory a step's large blocks come from the heap and stay there.

What is checked is the mechanism, glibc's two thresholds, not a page-fault count (which depends on
transparent huge pages and the kernel): a 64 MiB block, from ``malloc`` and from a torch tensor, is
served by its own ``mmap`` without :func:`keep_freed_memory` and from the heap with it (mmap
threshold raised), and the heap keeps the block's pages after it is freed (trim threshold raised).
"""

import subprocess
import sys

import pytest

CHILD = """
import ctypes, sys, torch
from pincode.train.host_memory import keep_freed_memory

libc = ctypes.CDLL(None)
libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
libc.free.argtypes = [ctypes.c_void_p]

def heap():
    for line in open("/proc/self/maps"):
        if line.rstrip().endswith("[heap]"):
            return tuple(int(v, 16) for v in line.split()[0].split("-"))
    return (0, 0)

applied = keep_freed_memory() if sys.argv[1] == "keep" else None
size = 64 << 20
p = libc.malloc(size)
ctypes.memset(p, 1, size)
lo, hi = heap()
malloc_in_heap = lo <= p and p + size <= hi
libc.free(p)
kept_after_free = heap()[1] >= p + size  # not trimmed: the freed pages stay in the process
x = torch.ones(size // 4)  # what a training step allocates: a large float32 activation
lo, hi = heap()
tensor_in_heap = lo <= x.data_ptr() and x.data_ptr() + size <= hi
print(applied, malloc_in_heap, kept_after_free, tensor_in_heap)
"""


def _child(mode: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc thresholds are Linux-only")
def test_large_blocks_come_from_the_heap_and_stay_there_after_keep_freed_memory():
    """Pass: without keep_freed_memory a 64 MiB block (malloc or a torch tensor) is not in the heap
    (glibc mmaps blocks above its threshold, at most 32 MiB); with it, keep_freed_memory applies,
    both blocks lie in the heap, and freeing the malloc'd one does not shrink the heap below it."""
    assert _child("plain") == ["None", "False", "False", "False"]
    assert _child("keep") == ["True", "True", "True", "True"]

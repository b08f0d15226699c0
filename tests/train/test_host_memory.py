"""Keeping freed host memory: after keep_freed_memory a step's large blocks stop faulting in afresh."""

import subprocess
import sys

import pytest

CHILD = """
import resource, sys, torch
from pincode.train.host_memory import keep_freed_memory
applied = keep_freed_memory() if sys.argv[1] == "keep" else None
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
x = torch.ones(8 << 20)  # warm torch's own first allocations
del x
start = faults()
for _ in range(40):  # 40 "steps", each allocating and touching 64 MiB, then freeing it
    x = torch.ones(16 << 20)
    del x
print(applied, faults() - start)
"""


def _faults(mode: str) -> tuple[str, int]:
    done = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, check=True)
    applied, count = done.stdout.split()
    return applied, int(count)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc thresholds are Linux-only")
def test_freed_blocks_are_reused_instead_of_faulted_in_again():
    """Pass: on Linux, keep_freed_memory applies, and 40 alloc/free cycles of 64 MiB fault in less than a
    third of the pages they fault in without it (without it each cycle faults its 16384 pages in; with
    it, here, the first 7 cycles do and then none)."""
    _, plain = _faults("plain")
    applied, kept = _faults("keep")
    assert applied == "True"
    assert plain > 40 * 16384 * 0.9  # every cycle faulted its 64 MiB in again
    assert kept < plain / 3

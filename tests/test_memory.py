"""``pincode.core.memory.peak_rss_mb``: a child reports its own peak, not the memory of the parent that forked it."""

import subprocess
import sys

import numpy as np

from pincode.core.memory import peak_rss_mb

CHILD = "import json; from pincode.core.memory import peak_rss_mb; print(json.dumps(peak_rss_mb()))"
RUSAGE_CHILD = "import resource; print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)"


def _run(code: str) -> float:
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def test_a_small_child_of_a_large_parent_reports_its_own_peak():
    ballast = np.ones(60_000_000)  # 480 MB touched in this (the parent) process
    parent = peak_rss_mb()
    own, inherited = _run(CHILD), _run(RUSAGE_CHILD)
    assert ballast.sum() == 60_000_000 and parent > 480
    assert inherited > 480  # what ru_maxrss says on Linux: the parent's memory at fork is counted
    assert 5 < own < 200 < parent  # the child's own image: a Python interpreter, pincode.core.memory only

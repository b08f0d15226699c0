"""Peak resident memory of this process, measured so that a child does not report its parent's.

``getrusage(RUSAGE_SELF).ru_maxrss`` of a process started by ``fork`` + ``exec`` also counts the
resident memory its parent had when it forked (Linux keeps the old image's high-water mark across
``exec``): a 60 MB child of a 17 GB bench process reports 17 GB. ``VmHWM`` in ``/proc/self/status``
is the high-water mark of this image only; it is used where it exists, ``ru_maxrss`` elsewhere.
"""

from __future__ import annotations

import re
import resource
from pathlib import Path

_VMHWM = re.compile(r"^VmHWM:\s+(\d+)\s+kB", re.MULTILINE)


def peak_rss_mb() -> float:
    """This process's peak resident memory [MiB] since it started (its own image, not its parent's)."""
    try:
        found = _VMHWM.search(Path("/proc/self/status").read_text(encoding="ascii", errors="replace"))
    except OSError:
        found = None
    if found:
        return int(found.group(1)) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0

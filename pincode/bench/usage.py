"""Where a bench stage's time and bytes go: CPU, waiting, I/O and disk, read from ``/proc``.

A stage runs in child processes (:mod:`pincode.bench.child`) that the bench waits for, so the
bench's own counters after the stage include the stage's: Linux adds a reaped child's CPU seconds
(``RUSAGE_CHILDREN``) and its I/O counters (``/proc/self/io``) to the parent's, the child's
own worker processes included once it has joined them. :func:`snapshot` reads those counters and
the machine-wide ones; :func:`stage_usage` turns two snapshots into the stage's figures:

- ``wall_s``; ``cpu_s``: user + system seconds of the stage's process tree (this process's own
  included: it does a stage in-process, e.g. writing the synthetic logs); ``cores_busy``:
  ``cpu_s / wall_s``, at most the usable cores;
- ``off_cpu_s``: ``max(0, wall_s - cpu_s / cores)``, wall seconds not explained by the tree's CPU
  even if it had kept every usable core busy: waiting for a core on a shared machine, for the
  disk, or a serial part that leaves a core idle;
- ``read_bytes`` / ``write_bytes``: bytes the tree made the block layer read / write (page-cache
  hits are not reads; a file deleted before write-back is not written, ``cancelled_write_bytes``
  counts it); ``rchar`` / ``wchar``: bytes through ``read``/``write`` calls, cache or not;
- machine-wide, over the stage (the machine may be shared: other jobs count too):
  ``io_pressure_some_s`` / ``io_pressure_full_s`` (``/proc/pressure/io``: seconds in which at
  least one / every non-idle task was stalled on I/O), ``cpu_pressure_some_s`` (seconds in which
  some runnable task waited for a core), ``iowait_s`` (``/proc/stat`` iowait summed over CPUs),
  ``load_avg_1m``: ``[at start, at end]``.

A figure the kernel does not offer (no PSI, not Linux) is None. :func:`disk_bytes` and
:func:`folder_sizes` give the space a folder takes on disk (allocated blocks, so sparse or
compressed files count what they use).
"""

from __future__ import annotations

import dataclasses
import os
import resource
import time
from pathlib import Path

from pincode.bench.machine import usable_cores

IO_FIELDS = ("rchar", "wchar", "read_bytes", "write_bytes", "cancelled_write_bytes")
"""The ``/proc/self/io`` counters a stage reports (bytes)."""


@dataclasses.dataclass(frozen=True)
class Snapshot:
    """Counters at one instant (see the module docstring); None where the kernel has none."""

    wall: float
    """``time.monotonic()`` [s]."""
    cpu_s: float
    """User + system seconds of this process and its reaped children."""
    io: dict[str, int] | None
    """:data:`IO_FIELDS` of this process and its reaped children [bytes]."""
    io_some_us: int | None
    io_full_us: int | None
    cpu_some_us: int | None
    """Pressure stall totals (``/proc/pressure/{io,cpu}``) [us]."""
    iowait_s: float | None
    """``/proc/stat`` iowait over every CPU [s]."""
    load_1m: float | None


def _read(path: str) -> str | None:
    try:
        with open(path, encoding="ascii") as handle:
            return handle.read()
    except OSError:
        return None


def _process_io() -> dict[str, int] | None:
    text = _read("/proc/self/io")
    if text is None:
        return None
    fields = dict(line.split(": ", 1) for line in text.splitlines() if ": " in line)
    return {name: int(fields[name]) for name in IO_FIELDS if name in fields}


def _pressure_total_us(resource_name: str, kind: str) -> int | None:
    """``total=`` of the ``kind`` (``some``/``full``) line of ``/proc/pressure/<resource_name>``."""
    text = _read(f"/proc/pressure/{resource_name}")
    for line in (text or "").splitlines():
        words = line.split()
        if words and words[0] == kind:
            return int(next(w for w in words if w.startswith("total=")).removeprefix("total="))
    return None


def _iowait_s() -> float | None:
    text = _read("/proc/stat")
    if not text or not text.startswith("cpu "):
        return None
    return int(text.splitlines()[0].split()[5]) / os.sysconf("SC_CLK_TCK")


def snapshot() -> Snapshot:
    """The counters now (this process, its reaped children, the machine)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    load = _read("/proc/loadavg")
    return Snapshot(
        wall=time.monotonic(),
        cpu_s=own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime,
        io=_process_io(),
        io_some_us=_pressure_total_us("io", "some"),
        io_full_us=_pressure_total_us("io", "full"),
        cpu_some_us=_pressure_total_us("cpu", "some"),
        iowait_s=_iowait_s(),
        load_1m=float(load.split()[0]) if load else None,
    )


def _delta_s(after: int | None, before: int | None) -> float | None:
    return None if after is None or before is None else (after - before) / 1e6


def stage_usage(before: Snapshot, after: Snapshot, cores: int | None = None) -> dict:
    """The figures of the stage between ``before`` and ``after`` (module docstring); ``cores``:
    the usable cores (default: this process's affinity)."""
    cores = cores or usable_cores()
    wall = after.wall - before.wall
    cpu = after.cpu_s - before.cpu_s
    out: dict = {
        "wall_s": round(wall, 3),
        "cpu_s": round(cpu, 3),
        "cores_busy": round(cpu / wall, 3) if wall > 0 else None,
        "off_cpu_s": round(max(0.0, wall - cpu / cores), 3),
    }
    for name in IO_FIELDS:
        out[name] = (
            after.io[name] - before.io[name]
            if after.io and before.io and name in after.io and name in before.io
            else None
        )
    out["io_pressure_some_s"] = _delta_s(after.io_some_us, before.io_some_us)
    out["io_pressure_full_s"] = _delta_s(after.io_full_us, before.io_full_us)
    out["cpu_pressure_some_s"] = _delta_s(after.cpu_some_us, before.cpu_some_us)
    out["iowait_s"] = (
        round(after.iowait_s - before.iowait_s, 3)
        if after.iowait_s is not None and before.iowait_s is not None
        else None
    )
    out["load_avg_1m"] = [before.load_1m, after.load_1m]
    return out


def disk_bytes(path: Path) -> int:
    """Bytes ``path`` (a file, or a folder and everything under it) takes on disk (allocated blocks;
    links are not followed); 0 when it does not exist."""
    path = Path(path)
    try:
        stat = path.lstat()
    except FileNotFoundError:
        return 0
    if not path.is_dir() or path.is_symlink():
        return stat.st_blocks * 512
    total = stat.st_blocks * 512
    for root, dirs, files in os.walk(path):
        for name in dirs + files:
            try:
                total += os.lstat(os.path.join(root, name)).st_blocks * 512
            except FileNotFoundError:  # removed while walking
                pass
    return total


def folder_sizes(root: Path, depth: int = 2) -> dict[str, int]:
    """``{relative path: disk bytes}`` of ``root`` (key ``"."``) and of its sub-folders down to
    ``depth`` levels (``lake``, ``lake/poses``, ...); files below a level count in their folder."""
    root = Path(root)
    out = {".": disk_bytes(root)}
    level = [root] if root.is_dir() else []
    for _ in range(depth):
        level = sorted(
            child for folder in level for child in folder.iterdir() if child.is_dir() and not child.is_symlink()
        )
        for folder in level:
            out[str(folder.relative_to(root))] = disk_bytes(folder)
    return out

"""One child-process runner for the benchmarks: a step in a fresh Python, its JSON read back.

A bench that wants a step's own peak resident memory runs the step as ``python -m MODULE ARGS``
(:func:`run_child`). The child does the step and prints one JSON object on a line of its own
(:func:`emit`), with its CPU seconds and peak memory from :func:`usage`; the parent reads the last
such line. Used by the ingest (:mod:`pincode.bench.ingest`), dataset (:mod:`pincode.bench.dataset`)
and DDP training (:mod:`pincode.bench.training`, ``-m torch.distributed.run``) benches.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
from collections.abc import Mapping, Sequence

from pincode.core.memory import peak_rss_mb


def run_child(
    module: str, args: Sequence[str], what: str, timeout_s: float, env: Mapping[str, str] | None = None
) -> dict:
    """Run ``python -m module *args`` and return the last JSON object it printed on stdout.

    ``what`` names the step in the error (``"ingest"``, ``"dataset build"``, ...); ``env`` replaces
    the child's environment when given.

    Raises:
        RuntimeError: the child exited non-zero (``"{what} failed (exit N): "`` and the last 2000
            characters of its stderr), or printed no line starting with ``{``.
        subprocess.TimeoutExpired: it ran longer than ``timeout_s`` seconds.
    """
    cmd = [sys.executable, "-m", module, *args]
    done = subprocess.run(
        cmd, capture_output=True, text=True, env=None if env is None else dict(env), timeout=timeout_s, check=False
    )
    if done.returncode != 0:
        raise RuntimeError(f"{what} failed (exit {done.returncode}): {done.stderr.strip()[-2000:]}")
    lines = [line for line in done.stdout.strip().splitlines() if line.startswith("{")]
    if not lines:
        raise RuntimeError(f"{what} printed no JSON line: {done.stderr.strip()[-2000:]}")
    return json.loads(lines[-1])


def usage(children: bool = False, prefix: str = "") -> dict[str, float]:
    """``{PREFIX + "cpu_s", PREFIX + "peak_rss_mb"}`` of this process (``children``: of its joined children).

    ``cpu_s`` is user + system seconds (every thread, DuckDB's and torch's included; on a shared
    machine far less dependent on the wait for a core than wall seconds); ``peak_rss_mb`` the
    peak resident memory [MiB]: this process's own (:func:`pincode.core.memory.peak_rss_mb`), or with
    ``children`` the largest child's ``ru_maxrss``, an upper bound that includes this process's
    resident memory when the child was forked.
    """
    found = resource.getrusage(resource.RUSAGE_CHILDREN if children else resource.RUSAGE_SELF)
    peak = found.ru_maxrss / 1024.0 if children else peak_rss_mb()
    return {f"{prefix}cpu_s": found.ru_utime + found.ru_stime, f"{prefix}peak_rss_mb": peak}


def emit(doc: dict) -> None:
    """Print ``doc`` as one JSON line: what :func:`run_child` reads back."""
    print(json.dumps(doc))

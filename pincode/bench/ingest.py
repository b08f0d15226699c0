"""Timing of ``ingest`` (read, validate, land, publish) and its peak memory, for ``pincode bench``.

:func:`bench_ingest` runs :func:`pincode.lake.ingest.ingest` in a fresh Python process
(:func:`pincode.bench.child.run_child`), so that the peak resident memory it reports is the
ingest's own, and returns seconds and rows per second per phase.

By hand: ``python -m pincode.bench.ingest SOURCE LAKE [CONFIG_JSON]`` prints the JSON of one ingest.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from pincode.bench.child import emit, run_child, usage
from pincode.lake.config import IngestConfig


def bench_ingest(
    source: str | Path, lake: str | Path, config: IngestConfig | None = None, timeout_s: float = 7200.0
) -> dict:
    """Ingest ``source`` into ``lake`` in a child process; returns its measurements.

    Returns:
        ``{"rows_in", "rows_kept", "days", "seconds": {hash, read, validate, land, publish, total},
        "rows_per_s": {read, validate, land, publish, total}, "cpu_s", "peak_rss_mb", "workers_cpu_s",
        "workers_peak_rss_mb"}`` (``cpu_s``: user + system seconds of the child, DuckDB's threads
        included; wall seconds on a loaded machine mostly measure the wait for a core; ``workers_*``:
        the child's publish workers with ``config.workers > 1``, their sum of CPU seconds and the
        largest one's peak memory, 0 without workers).
    """
    config = config or IngestConfig()
    args = [str(source), str(lake), json.dumps(dataclasses.asdict(config))]
    return run_child("pincode.bench.ingest", args, "ingest", timeout_s)


def _main(argv: list[str]) -> None:
    from pincode.lake.ingest import ingest

    source, lake = argv[0], argv[1]
    if len(argv) > 2:
        fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(argv[2]).items()}
        config = IngestConfig(**fields)
    else:
        config = IngestConfig()
    summary = ingest(source, lake, config)
    seconds = dict(summary.seconds)
    rows = summary.rows_in
    rates = {k: (rows / s if s > 0 else None) for k, s in seconds.items() if k != "hash"}
    emit(
        {
            "rows_in": rows,
            "rows_kept": summary.rows_kept,
            "days": len(summary.days_published),
            "seconds": seconds,
            "rows_per_s": rates,
            **usage(),
            **usage(children=True, prefix="workers_"),
        }
    )  # the publish workers, once they are joined


if __name__ == "__main__":
    _main(sys.argv[1:])

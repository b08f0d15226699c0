"""Timing of ``ingest`` (read, validate, land, publish) and its peak memory, for ``pincode bench``.

:func:`bench_ingest` runs :func:`pincode.lake.ingest.ingest` in a fresh Python process, so that the
peak resident memory it reports is the ingest's own, and returns seconds and rows per second per
phase. :func:`write_landing_files` writes fast synthetic landing files (``robots`` x 86400 records
per day, 1 Hz with phase and jitter, 0.4 % duplicates, a few corrupt rows) when the simulator's
output is not wanted; :func:`bench_case` combines the two into one ``pipeline.cases`` entry
(DESIGN §8) for the ingest stages.

By hand: ``python -m pincode.lake.bench SOURCE LAKE [CONFIG_JSON]`` prints the JSON of one ingest.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pincode.lake.config import IngestConfig


def write_landing_files(out: str | Path, days: int, robots: int, start: str = "2026-01-05", seed: int = 0) -> int:
    """Write ``days`` files ``poses_YYYY-MM-DD.parquet`` of ``robots`` robots into ``out``; returns rows.

    Not a fleet model (``pincode simulate`` is): a smooth random drive per robot, enough to time
    the ingest. Records are in time order across robots, as a fleet export would be.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    total = 0
    first = dt.date.fromisoformat(start)
    ids = np.array([f"robot-{i:03d}" for i in range(robots)], dtype=object)
    for d in range(days):
        day = first + dt.timedelta(days=d)
        t0 = dt.datetime.combine(day, dt.time(), dt.timezone.utc).timestamp()
        n = 86400
        phase = rng.uniform(0.05, 0.95, robots)
        t = t0 + np.arange(n)[:, None] + phase[None, :] + rng.normal(0, 0.05, (n, robots))
        v = np.clip(0.8 + 0.5 * np.sin(np.cumsum(rng.normal(0, 0.02, (n, robots)), axis=0)), 0, 1.5)
        omega = 0.3 * np.sin(np.cumsum(rng.normal(0, 0.05, (n, robots)), axis=0))
        theta = np.cumsum(omega, axis=0)
        x = np.cumsum(v * np.cos(theta), axis=0)
        y = np.cumsum(v * np.sin(theta), axis=0)
        rows = {"robot_id": np.broadcast_to(ids, (n, robots)).ravel(), "ts": t.ravel(), "x": x.ravel(),
                "y": y.ravel(), "theta": theta.ravel(), "v": v.ravel(), "omega": omega.ravel()}
        dup = rng.random(n * robots) < 0.004
        bad = rng.random(n * robots) < 2e-4
        rows["x"][bad] = np.nan
        order = np.concatenate([np.arange(n * robots), np.flatnonzero(dup)])
        table = pa.table({
            "robot_id": pa.array(rows["robot_id"][order], pa.string()),
            "ts": pa.array((rows["ts"][order] * 1e6).astype(np.int64), pa.timestamp("us", tz="UTC")),
            **{c: pa.array(rows[c][order], pa.float64()) for c in ("x", "y", "theta", "v", "omega")},
        })
        pq.write_table(table, out / f"poses_{day.isoformat()}.parquet", compression="zstd")
        total += table.num_rows
    return total


def bench_ingest(source: str | Path, lake: str | Path, config: IngestConfig | None = None,
                 timeout_s: float = 7200.0) -> dict:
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
    cmd = [sys.executable, "-m", "pincode.lake.bench", str(source), str(lake), json.dumps(dataclasses.asdict(config))]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"ingest failed (exit {done.returncode}): {done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def bench_case(days: int, robots: int, workdir: str | Path, config: IngestConfig | None = None, seed: int = 0) -> dict:
    """Time the ingest of fresh synthetic landing files of ``days x robots`` under ``workdir``.

    Returns a ``pipeline.cases`` entry: ``{"days", "robots", "rows", "seconds": {stage: s},
    "rows_per_s", "peak_rss_mb", "generate_s"}``.
    """
    root = Path(workdir) / f"ingest-bench-{days}d-{robots}r-{seed}"
    started = time.monotonic()
    rows = write_landing_files(root / "landing", days, robots, seed=seed)
    generate_s = time.monotonic() - started
    result = bench_ingest(root / "landing", root / "lake", config)
    return {"days": days, "robots": robots, "rows": rows, "seconds": result["seconds"],
            "rows_per_s": result["rows_per_s"], "peak_rss_mb": result["peak_rss_mb"], "generate_s": generate_s}


def _main(argv: list[str]) -> None:
    from pincode.lake.ingest import ingest

    source, lake = argv[0], argv[1]
    config = IngestConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(argv[2]).items()}) \
        if len(argv) > 2 else IngestConfig()
    summary = ingest(source, lake, config)
    seconds = dict(summary.seconds)
    rows = summary.rows_in
    rates = {k: (rows / s if s > 0 else None) for k, s in seconds.items() if k != "hash"}
    usage = resource.getrusage(resource.RUSAGE_SELF)
    workers = resource.getrusage(resource.RUSAGE_CHILDREN)   # the publish workers, once they are joined
    print(json.dumps({"rows_in": rows, "rows_kept": summary.rows_kept, "days": len(summary.days_published),
                      "seconds": seconds, "rows_per_s": rates, "cpu_s": usage.ru_utime + usage.ru_stime,
                      "peak_rss_mb": usage.ru_maxrss / 1024.0,
                      "workers_cpu_s": workers.ru_utime + workers.ru_stime,
                      "workers_peak_rss_mb": workers.ru_maxrss / 1024.0}))


if __name__ == "__main__":
    _main(sys.argv[1:])

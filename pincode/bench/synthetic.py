"""The benchmarks' one synthetic writer: fast landing files for timing the ingest and the pipeline.

:func:`write_landing_files` writes ``robots`` x 86400 records per day, 1 Hz with phase and jitter,
0.4 % duplicates and a few corrupt rows (NaN ``x``), when the simulator's output is not wanted
(``pincode bench pipeline --source synthetic``). Seeded and deterministic.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq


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
        rows = {
            "robot_id": np.broadcast_to(ids, (n, robots)).ravel(),
            "ts": t.ravel(),
            "x": x.ravel(),
            "y": y.ravel(),
            "theta": theta.ravel(),
            "v": v.ravel(),
            "omega": omega.ravel(),
        }
        dup = rng.random(n * robots) < 0.004
        bad = rng.random(n * robots) < 2e-4
        rows["x"][bad] = np.nan
        order = np.concatenate([np.arange(n * robots), np.flatnonzero(dup)])
        table = pa.table(
            {
                "robot_id": pa.array(rows["robot_id"][order], pa.string()),
                "ts": pa.array((rows["ts"][order] * 1e6).astype(np.int64), pa.timestamp("us", tz="UTC")),
                **{c: pa.array(rows[c][order], pa.float64()) for c in ("x", "y", "theta", "v", "omega")},
            }
        )
        pq.write_table(table, out / f"poses_{day.isoformat()}.parquet", compression="zstd")
        total += table.num_rows
    return total

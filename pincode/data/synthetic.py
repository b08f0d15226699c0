"""A fast synthetic raw-pose lake for tests of the dataset stages alone (no simulator, no ingest).

Not a fleet model (``pincode simulate`` is): robots alternate between parked spells and drives at
a smoothly varying speed and turn rate, logged at ~1 Hz with a per-robot phase, jitter and
dropped records (some gaps longer than 5 s), written straight into the lake layout
``LAKE/poses/date=YYYY-MM-DD/part-0.parquet`` (sorted by robot_id, ts). Seeded and deterministic.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pincode.core.angles import wrap_angle
from pincode.core.channels import SERIES
from pincode.lake.layout import day_dir

RAW_SCHEMA = pa.schema(
    [
        ("robot_id", pa.string()),
        ("ts", pa.timestamp("us", tz="UTC")),
        ("x", pa.float64()),
        ("y", pa.float64()),
        ("theta", pa.float64()),
        ("v", pa.float64()),
        ("omega", pa.float64()),
        ("source_file", pa.string()),
    ]
)


def _robot_day(rng: np.random.Generator, day0_s: float, state: np.ndarray) -> dict[str, np.ndarray]:
    """One robot's records over one day; ``state = [x, y, theta]`` carries across days."""
    n = 86400
    moving = np.repeat(rng.random(n // 300 + 1) < 0.5, 300)[:n]  # 5-minute spells, ~half moving
    speed = np.where(moving, 0.8 + 0.6 * np.sin(np.cumsum(rng.normal(0, 0.05, n))), 0.0)
    turn = np.where(moving, 0.3 * np.sin(np.cumsum(rng.normal(0, 0.1, n))), 0.0)
    theta = state[2] + np.cumsum(turn)
    x = state[0] + np.cumsum(speed * np.cos(theta))
    y = state[1] + np.cumsum(speed * np.sin(theta))
    state[:] = (x[-1], y[-1], theta[-1])
    t = day0_s + rng.uniform(0, 1) + np.arange(n) + rng.uniform(-0.1, 0.1, n)
    keep = rng.random(n) > 0.02  # 2 % drops
    keep &= ~np.repeat(rng.random(n // 600 + 1) < 0.01, 600)[:n]  # rare 10-minute outages
    return {
        "t": t[keep],
        "x": x[keep] + rng.normal(0, 0.01, keep.sum()),
        "y": y[keep],
        "theta": wrap_angle(theta[keep]),
        "v": speed[keep],
        "omega": turn[keep],
    }


def write_synthetic_lake(
    lake: str | Path, days: int, robots: int, seed: int = 0, first_day: dt.date = dt.date(2025, 1, 1)
) -> int:
    """Write ``days`` x ``robots`` of synthetic raw poses into ``lake``; returns the row count."""
    rng = np.random.default_rng(seed)
    states = np.column_stack([rng.uniform(0, 200, robots), rng.uniform(0, 100, robots), rng.uniform(-3, 3, robots)])
    names = [f"r{k:03d}" for k in range(robots)]
    total = 0
    for d in range(days):
        day = first_day + dt.timedelta(days=d)
        day0_s = dt.datetime(day.year, day.month, day.day, tzinfo=dt.timezone.utc).timestamp()
        tables = []
        for k, name in enumerate(names):
            rec = _robot_day(rng, day0_s, states[k])
            inside = (rec["t"] >= day0_s) & (rec["t"] < day0_s + 86400)
            n = int(inside.sum())
            tables.append(
                pa.table(
                    {
                        "robot_id": pa.array([name] * n, pa.string()),
                        "ts": pa.array(np.round(rec["t"][inside] * 1e6).astype(np.int64), pa.timestamp("us", tz="UTC")),
                        **{c: rec[c][inside] for c in SERIES},
                        "source_file": pa.array(["synthetic"] * n, pa.string()),
                    },
                    schema=RAW_SCHEMA,
                )
            )
            total += n
        folder = day_dir(Path(lake), "poses", day)
        folder.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.concat_tables(tables), folder / "part-0.parquet", compression="zstd")
    return total

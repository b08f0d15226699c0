"""Tiny lakes for the dataset tests, written directly as Parquet in the lake layout (DESIGN §3)."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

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

DAY0 = dt.date(2025, 1, 6)
"""First day of the fixture lakes (a Monday)."""


def epoch_s(day: dt.date, seconds: float = 0.0) -> float:
    """Epoch seconds of ``seconds`` after ``day``'s UTC midnight."""
    return dt.datetime(day.year, day.month, day.day, tzinfo=dt.timezone.utc).timestamp() + seconds


def write_raw_lake(lake: Path, records: dict[str, dict[str, np.ndarray]]) -> Path:
    """Write robots' raw records (``{robot: {"t": epoch s, "x", "y", "theta", ["v", "omega"]}}``)
    as ``lake/poses/date=*/part-0.parquet``, sorted by ``robot_id, ts``; absent v/omega -> null."""
    rows = []
    for robot, rec in records.items():
        t = np.asarray(rec["t"], dtype=np.float64)
        us = np.round(t * 1e6).astype(np.int64)
        n = t.shape[0]
        v = rec.get("v")
        omega = rec.get("omega")
        rows.append(
            pa.table(
                {
                    "robot_id": [robot] * n,
                    "ts": pa.array(us, type=pa.timestamp("us", tz="UTC")),
                    "x": np.asarray(rec["x"], float),
                    "y": np.asarray(rec["y"], float),
                    "theta": np.asarray(rec["theta"], float),
                    "v": pa.array(None if v is None else np.asarray(v, float), type=pa.float64())
                    if v is not None
                    else pa.nulls(n, pa.float64()),
                    "omega": pa.array(np.asarray(omega, float)) if omega is not None else pa.nulls(n, pa.float64()),
                    "source_file": ["fixture"] * n,
                },
                schema=RAW_SCHEMA,
            )
        )
    table = pa.concat_tables(rows).sort_by([("robot_id", "ascending"), ("ts", "ascending")])
    days = np.floor(pa.compute.cast(table["ts"], pa.int64()).to_numpy() / 86_400e6).astype(np.int64)
    for d in np.unique(days):
        day = dt.date(1970, 1, 1) + dt.timedelta(days=int(d))
        folder = lake / "poses" / f"date={day.isoformat()}"
        folder.mkdir(parents=True, exist_ok=True)
        pq.write_table(table.filter(pa.array(days == d)), folder / "part-0.parquet")
    return lake


@pytest.fixture
def raw_lake(tmp_path):
    """A function writing records into a fresh lake under tmp_path; returns the lake root."""

    def make(records, name="lake"):
        return write_raw_lake(tmp_path / name, records)

    return make


def straight(t, speeds, heading=0.0, logged=True):
    """Records at times ``t`` of a robot driving along ``heading`` at piecewise speeds.

    ``speeds`` is a callable of the time since start (s) giving speed [m/s] per interval; records
    at whole seconds make the resampled series equal the records, so distances are exact.
    """
    t = np.asarray(t, dtype=float)
    v = speeds(t - t[0])
    d = np.concatenate([[0.0], np.cumsum(v[:-1] * np.diff(t))])
    rec = {"t": t, "x": d * np.cos(heading), "y": d * np.sin(heading), "theta": np.full_like(t, heading)}
    if logged:
        rec["v"], rec["omega"] = v, np.zeros_like(t)
    return rec


def movers(t0: float):
    """Four robots over 1500 s from ``t0`` (a multiple of 10 s) with hand-computable top-2 movers.

    Distances over a 240 s window starting ``r`` s after t0 (r = 0 .. 1260):
    a: 240 m always; b: 0.5 m/s then 1.5 m/s from r = 1000, so 120 (r + 240 <= 1000), r - 640
    (between), 360 (r >= 1000); c: 0 (parked); d: 480 m, but its segment ends at r = 600, so it
    is eligible only for r <= 360. Top-2: r <= 360 -> [d, a]; 360 < r < 880 -> [a, b];
    r = 880 -> a tie at 240 m broken by id -> [a, b]; r > 880 -> [b, a].
    """
    t = t0 + np.arange(0, 1501.0)
    return {
        "a": straight(t, lambda r: np.full_like(r, 1.0), heading=0.3),
        "b": straight(t, lambda r: np.where(r < 1000, 0.5, 1.5), heading=1.2),
        "c": straight(t, lambda r: np.zeros_like(r), heading=-2.0),
        "d": straight(t[:601], lambda r: np.full_like(r, 2.0), heading=3.0),
    }


def expected_top2(r: int) -> list[str]:
    """The hand-computed top-2 of :func:`movers` for a window starting r s after t0."""
    if r <= 360:
        return ["d", "a"]
    if r <= 880:
        return ["a", "b"]
    return ["b", "a"]


def lake_1hz_rows(lake: Path):
    """The lake's ``poses_1hz`` rows as a DataFrame indexed by ``(robot_id, t)`` [epoch s], sorted."""
    from pincode.lake.duck import connect

    con = connect()
    rows = con.execute(
        f"select robot_id, segment_id, epoch_us(ts) // 1000000 as t, x, y, theta, v, omega "
        f"from read_parquet('{lake}/poses_1hz/date=*/part-*.parquet')"
    ).df()
    con.close()
    return rows.set_index(["robot_id", "t"]).sort_index()


@pytest.fixture
def two_day_lake(raw_lake):
    """The four hand-computed movers on day 0 and again (shifted) on day 1: one train, one val day."""
    first = movers(epoch_s(DAY0, 3600))
    second = movers(epoch_s(DAY0, 86400 + 7200))
    records = {k: {c: np.concatenate([first[k][c], second[k][c]]) for c in first[k]} for k in first}
    return raw_lake(records)

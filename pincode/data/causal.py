"""The causal 1 Hz series: what a live system knows of each robot at every whole second.

The resampled ``poses_1hz`` series is one cubic spline per segment, so its sample at second ``s``
depends on raw records after ``s`` (up to the end of the segment; most of it within a few
seconds): a look-ahead no live forecast has. The *causal* sample at ``s`` uses only records at or
before ``s``: the newest record ``r`` with ``ts_r <= s``, advanced to ``s`` on its own logged
odometry ``(v, omega)`` held constant over ``s - ts_r`` (an exact unicycle arc,
:func:`pincode.core.arcs.propagate`), which is what ``pincode forecast --lake --at`` does for
a live start. Its ``v, omega`` are the record's (0 where the source logged none, the robot then
held where it was logged). A second whose newest record is older than ``max_age_s`` has no causal
sample (NaN): the robot's log has a gap there.

Because a sample depends on nothing after its own second, the start pose of a window at ``t0``
and its history ``t0 - Hh .. t0 - 1`` read from this series depend only on records at or before
``t0``, bit for bit, and one shared series serves every window (like ``series.npy``).
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq

from pincode.core.arcs import propagate
from pincode.core.channels import SERIES
from pincode.data.partitions import list_days
from pincode.data.series import Runs

CAUSAL_SERIES = "causal_series.npy"
"""File name of the causal series in a dataset folder: float32 ``(rows, 5)``, the rows of ``series.npy``."""
DAY_S = 86400


def causal_samples(ts_s: np.ndarray, records: np.ndarray, grid_s: np.ndarray, max_age_s: float) -> np.ndarray:
    """Causal samples of one robot at ``grid_s`` from its raw records.

    Args:
        ts_s: ``(K,)`` float64 record times [s since the epoch], non-decreasing.
        records: ``(K, 5)`` float64 ``x, y, theta, v, omega`` [m, m, rad, m/s, rad/s] (``v, omega``
            may be NaN: not logged).
        grid_s: ``(G,)`` int64 or float64 sample instants [s since the epoch].
        max_age_s: oldest record [s] a sample may be advanced from.

    Returns:
        ``(G, 5)`` float64: the newest record at or before each instant advanced to it on its own
        odometry (NaN odometry counts as 0 and is stored as 0); NaN rows where no record is at most
        ``max_age_s`` old.
    """
    grid = np.asarray(grid_s, dtype=np.float64)
    out = np.full((grid.shape[0], 5), np.nan)
    if ts_s.shape[0] == 0 or grid.shape[0] == 0:
        return out
    newest = np.searchsorted(ts_s, grid, side="right") - 1
    ok = newest >= 0
    age = np.where(ok, grid - ts_s[np.maximum(newest, 0)], np.inf)
    ok &= age <= max_age_s
    if not ok.any():
        return out
    rec = records[newest[ok]]
    rates = np.nan_to_num(rec[:, 3:5], nan=0.0)
    out[ok, :3] = propagate(rec[:, :3], rates, age[ok])
    out[ok, 3:] = rates
    return out


def _read_day(path_list: list[Path]) -> tuple[dict[str, tuple[int, int]], np.ndarray, np.ndarray]:
    """A ``poses`` day partition sorted by ``(robot_id, ts)``: ``(bounds, ts_s (K,) float64, values (K, 5))``,
    ``bounds`` robot -> its rows ``[lo, hi)``.

    The robot ids are sorted as codes (their rank among the day's distinct ids, which numpy orders
    as it orders the strings), so no string array of the day is built or sorted; a partition
    already in that order (the lake's are) is not reordered.
    """
    table = pq.read_table(path_list, columns=["robot_id", "ts", *SERIES])
    ts_us = pc.cast(table.column("ts"), "int64").to_numpy(zero_copy_only=False)
    encoded = pc.dictionary_encode(table.column("robot_id")).combine_chunks()
    names = encoded.dictionary.to_numpy(zero_copy_only=False).astype(str)
    by_name = np.argsort(names, kind="stable")
    rank = np.empty(by_name.shape[0], dtype=np.int64)
    rank[by_name] = np.arange(by_name.shape[0])
    code = rank[encoded.indices.to_numpy(zero_copy_only=False)]
    values = np.column_stack([table.column(c).to_numpy(zero_copy_only=False).astype(np.float64) for c in SERIES])
    dc, dt_us = np.diff(code), np.diff(ts_us)
    if not ((dc > 0) | ((dc == 0) & (dt_us > 0))).all():
        order = np.lexsort((ts_us, code))
        code, ts_us, values = code[order], ts_us[order], values[order]
    first = np.flatnonzero(np.r_[True, code[1:] != code[:-1]]) if code.size else np.zeros(0, np.int64)
    ends = np.r_[first[1:], code.shape[0]]
    bounds = {str(names[by_name[code[a]]]): (int(a), int(b)) for a, b in zip(first, ends)}
    return bounds, ts_us / 1e6, values


def _epoch(day: dt.date) -> int:
    return int(dt.datetime(day.year, day.month, day.day, tzinfo=dt.timezone.utc).timestamp())


def write_causal_series(lake: Path, runs: Runs, path: Path, max_age_s: float) -> int:
    """Fill ``path`` (float32 ``(runs.rows, 5)``) with the causal samples of every stored row.

    Reads the lake's raw ``poses`` one day at a time (plus the newest records of the day before, so
    a run crossing midnight or starting at 00:00 sees its last record); memory holds one day.

    Returns:
        The number of rows that have a causal sample (the others stay NaN).
    """
    series = np.lib.format.open_memmap(path, mode="w+", dtype=np.float32, shape=(runs.rows, 5))
    series[:] = np.nan
    if runs.rows == 0:
        series.flush()
        return 0
    pose_days = list_days(Path(lake), "poses")
    first_day = dt.datetime.fromtimestamp(int(runs.start_s.min()), dt.timezone.utc).date()
    last_day = dt.datetime.fromtimestamp(int(runs.end_s.max()), dt.timezone.utc).date()
    run_robots, run_code = np.unique(runs.robot_id.astype(str), return_inverse=True)
    by_robot = {str(robot): np.flatnonzero(run_code == k) for k, robot in enumerate(run_robots)}
    carry: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # robot -> its newest records of the previous day
    filled = 0
    day = first_day - dt.timedelta(days=1)
    while day <= last_day:
        files = pose_days.get(day)
        day_a = _epoch(day)
        if files is None:
            carry = {}
            day += dt.timedelta(days=1)
            continue
        bounds, ts_s, values = _read_day(files)
        next_carry: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for robot, run_idx in by_robot.items():
            lo, hi = bounds.get(robot, (0, 0))
            r_ts, r_val = ts_s[lo:hi], values[lo:hi]
            tail = r_ts >= day_a + DAY_S - max_age_s - 1
            next_carry[robot] = (r_ts[tail], r_val[tail])
            if robot in carry:
                r_ts = np.r_[carry[robot][0], r_ts]
                r_val = np.r_[carry[robot][1], r_val]
            filled += _fill_robot_day(series, runs, run_idx, r_ts, r_val, day_a, max_age_s)
        carry = next_carry
        day += dt.timedelta(days=1)
    series.flush()
    del series
    return filled


def _fill_robot_day(
    series: np.ndarray,
    runs: Runs,
    run_idx: Iterable[int],
    ts_s: np.ndarray,
    values: np.ndarray,
    day_a: int,
    max_age_s: float,
) -> int:
    """Write the causal samples of ``run_idx``'s seconds that fall on the day starting at ``day_a``."""
    filled = 0
    for k in run_idx:
        a = max(int(runs.start_s[k]), day_a)
        b = min(int(runs.end_s[k]), day_a + DAY_S - 1)
        if a > b:
            continue
        grid = np.arange(a, b + 1, dtype=np.int64)
        samples = causal_samples(ts_s, values, grid, max_age_s)
        dest = int(runs.row_offset[k]) + (a - int(runs.start_s[k]))
        series[dest : dest + grid.shape[0]] = samples.astype(np.float32)
        filled += int(np.isfinite(samples[:, 0]).sum())
    return filled

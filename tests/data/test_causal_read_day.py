"""The causal series' day reader: the same rows, in the same order, as sorting the robot id strings."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pincode.core.channels import SERIES
from pincode.data.causal import _read_day


def _poses(path, robot_ids: list[str], ts_us: np.ndarray, rng: np.random.Generator) -> None:
    n = len(robot_ids)
    table = pa.table(
        {
            "robot_id": pa.array(robot_ids, pa.string()),
            "ts": pa.array(ts_us, pa.timestamp("us", tz="UTC")),
            **{c: pa.array(rng.normal(size=n)) for c in SERIES},
        }
    )
    pq.write_table(table, path)


def _by_string_sort(path) -> tuple[dict, np.ndarray, np.ndarray]:
    """The reference: the day sorted by (robot id string, ts) with numpy's string order."""
    table = pq.read_table(path)
    ts_us = table["ts"].cast(pa.int64()).to_numpy()
    robots = table["robot_id"].to_numpy(zero_copy_only=False).astype(str)
    values = np.column_stack([table[c].to_numpy() for c in SERIES])
    order = np.lexsort((ts_us, robots))
    robots, ts_us, values = robots[order], ts_us[order], values[order]
    names, first = np.unique(robots, return_index=True)
    bounds = {str(r): (int(a), int(b)) for r, a, b in zip(names, first, np.r_[first[1:], robots.shape[0]])}
    return bounds, ts_us / 1e6, values


@pytest.mark.parametrize("shuffled", [False, True])
def test_read_day_matches_the_string_sort_bit_for_bit(tmp_path, shuffled):
    """Pass: robots whose ids sort differently as strings than by first appearance ("r-10" before
    "r-2", a non-ASCII id), records interleaved in time order as an export writes them (or shuffled):
    bounds, times and values equal the string sort's exactly, and a partition already in that order
    comes back as it is."""
    rng = np.random.default_rng(4)
    names = ["r-2", "r-10", "r-1", "rö-3", "R-9"]
    per = 50
    robots = [names[i % len(names)] for i in range(per * len(names))]
    ts = 1_767_571_200_000_000 + np.repeat(np.arange(per), len(names)) * 1_000_000 + rng.integers(0, 999, per * 5)
    order = rng.permutation(len(robots)) if shuffled else np.arange(len(robots))
    path = tmp_path / "part-0.parquet"
    _poses(path, [robots[i] for i in order], ts[order], rng)
    want = _by_string_sort(path)
    got = _read_day([path])
    assert got[0] == want[0] and list(got[0]) == sorted(names)
    assert np.array_equal(got[1], want[1]) and np.array_equal(got[2], want[2])
    sorted_path = tmp_path / "sorted.parquet"
    bounds, ts_s, values = want
    flat = [name for name, (a, b) in sorted(bounds.items(), key=lambda kv: kv[1]) for _ in range(b - a)]
    table = pa.table(
        {
            "robot_id": pa.array(flat, pa.string()),
            "ts": pa.array(np.round(ts_s * 1e6).astype(np.int64), pa.timestamp("us", tz="UTC")),
            **{c: pa.array(values[:, k]) for k, c in enumerate(SERIES)},
        }
    )
    pq.write_table(table, sorted_path)
    again = _read_day([sorted_path])
    assert again[0] == bounds and np.array_equal(again[2], values)

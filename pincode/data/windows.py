"""Window selection: 240 s windows every 10 s with the top-N movers, by SQL over ``poses_1hz``.

The ranking itself is ``sql/window_top_n.sql`` run by DuckDB one start day at a time (that day's
partition plus the next day's, for windows ending after midnight), so memory holds a day. This
module applies the split rules and counts every start it skips, by reason:

- ``crosses_split``: the window's last sample lies on a day of another split, or the window (its
  history included) comes within ``edge_pad_s`` of a midnight that another split's day lies across:
  the resampler splines a segment across midnight from ``edge_pad_s`` of the neighbouring day's
  records (:mod:`pincode.data.resample`), so such samples depend on the other split's logs (a test
  day's poses moved the last seconds of the val day before it: ``tests/data/test_holdout_poison.py``);
- ``ends_outside_range``: the window's last sample lies on a day without data or outside the range;
- ``no_eligible_robot``: some robot logged at the start, none with a complete segment over the window;
- ``fewer_than_n_eligible``: between 1 and N - 1 robots had a complete segment.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from pincode.core.errors import DataError
from pincode.core.progress import Progress
from pincode.core.sqlfiles import load_sql
from pincode.data.config import DatasetConfig

SKIP_REASONS = ("crosses_split", "ends_outside_range", "no_eligible_robot", "fewer_than_n_eligible")


@dataclass
class WindowSelection:
    """The kept windows, in start order (all splits together).

    Attributes:
        start_s: ``(n,)`` int64 epoch seconds of each window's first sample.
        split: ``(n,)`` object split name per window.
        robot_ids: ``(n, N)`` object robot ids in rank order (farthest first).
        distance_m: ``(n, N)`` float64 distance travelled in the window [m].
        segment_ids: ``(n, N)`` int64 the segment each slot's samples come from.
        skipped: starts skipped, by reason (:data:`SKIP_REASONS`).
    """

    start_s: np.ndarray
    split: np.ndarray
    robot_ids: np.ndarray
    distance_m: np.ndarray
    segment_ids: np.ndarray
    skipped: dict[str, int] = field(default_factory=lambda: {r: 0 for r in SKIP_REASONS})

    @property
    def n(self) -> int:
        """Number of kept windows."""
        return int(self.start_s.shape[0])


def _epoch_day(day: dt.date) -> int:
    return int(dt.datetime(day.year, day.month, day.day, tzinfo=dt.timezone.utc).timestamp())


def _flat(column: pa.ChunkedArray, n: int, width: int, dtype) -> np.ndarray:
    values = pc.list_flatten(column).to_numpy(zero_copy_only=False)
    return np.asarray(values, dtype=dtype).reshape(n, width)


def fleet_size(con, files: list[str]) -> int:
    """Distinct robots in the given ``poses_1hz`` files."""
    if not files:
        return 0
    return int(con.execute(load_sql("window_fleet"), {"files": files}).fetchall()[0][0])


def select_windows(
    con,
    days: dict[dt.date, list[Path]],
    splits: dict[dt.date, str],
    config: DatasetConfig,
    progress: Progress | None = None,
) -> WindowSelection:
    """Windows of every day in ``splits`` from the ``poses_1hz`` files in ``days``.

    Raises:
        DataError: ``top_n`` exceeds the number of robots with 1 Hz data in the range.
    """
    all_files = [str(p) for d in splits for p in days[d]]
    fleet = fleet_size(con, all_files)
    if config.top_n > fleet:
        raise DataError(
            f"top_n = {config.top_n} robots per window, but the lake has only {fleet} robot(s) with "
            f"1 Hz data in {min(splits)} .. {max(splits)}; lower --top-n"
        )
    W, N = config.window_s, config.top_n
    if progress is not None:
        progress.total = (progress.total or 0) + len(splits)
    parts: list[pa.Table] = []
    part_split: list[np.ndarray] = []
    skipped = {r: 0 for r in SKIP_REASONS}
    for day, split in splits.items():
        nxt = day + dt.timedelta(days=1)
        files = [str(p) for p in days[day]] + ([str(p) for p in days[nxt]] if nxt in splits else [])
        start, end = _epoch_day(day), _epoch_day(nxt)
        table = con.sql(
            load_sql("window_top_n"),
            params={
                "files": files,
                "day_start": start,
                "day_end": end,
                "window_s": W,
                "slide_s": config.slide_s,
                "top_n": N,
            },
        ).to_arrow_table()
        start_s = table["start_s"].to_numpy()
        same_day = start_s + W < end
        end_day_ok = same_day | (splits.get(nxt) == split)
        skipped["crosses_split" if nxt in splits else "ends_outside_range"] += int((~end_day_ok).sum())
        # a guard band at a midnight between two splits: no sample within edge_pad_s of the other split
        pad, prv, guarded = config.edge_pad_s, day - dt.timedelta(days=1), end_day_ok.copy()
        if nxt in splits and splits[nxt] != split:
            guarded &= start_s + W < end - pad
        if prv in splits and splits[prv] != split:
            guarded &= start_s - config.history_s >= start + pad
        skipped["crosses_split"] += int((end_day_ok & ~guarded).sum())
        end_day_ok = guarded
        n_eligible = table["n_eligible"].to_numpy()
        skipped["no_eligible_robot"] += int((end_day_ok & (n_eligible == 0)).sum())
        skipped["fewer_than_n_eligible"] += int((end_day_ok & (n_eligible > 0) & (n_eligible < N)).sum())
        keep = end_day_ok & (n_eligible >= N)
        if keep.any():
            parts.append(table.filter(pa.array(keep)))
            part_split.append(np.full(int(keep.sum()), split, dtype=object))
        if progress is not None:
            progress.update(1, note=f"{day.isoformat()} {split}")
    if not parts:
        return WindowSelection(
            np.zeros(0, np.int64),
            np.zeros(0, object),
            np.zeros((0, N), object),
            np.zeros((0, N)),
            np.zeros((0, N), np.int64),
            skipped,
        )
    table = pa.concat_tables(parts)
    n = table.num_rows
    return WindowSelection(
        start_s=table["start_s"].to_numpy().astype(np.int64),
        split=np.concatenate(part_split),
        robot_ids=_flat(table["robot_ids"], n, N, object),
        distance_m=_flat(table["distance_m"], n, N, np.float64),
        segment_ids=_flat(table["segment_ids"], n, N, np.int64),
        skipped=skipped,
    )

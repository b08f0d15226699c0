"""The shared per-robot series of a dataset and the offsets that index it (no per-window copies).

Every slot (window, robot) of a kept window covers the samples ``[s, s + W]`` of one robot's
segment. Per split, the covered intervals of each (robot, segment) are merged into *runs* of
consecutive seconds; runs are stored back to back in ``series.npy`` (float32 ``(rows, 5)``: x, y,
theta, v, omega), train runs first. A slot's offset is the row of its ``t = 0`` sample, so window
``i`` is ``series[offsets[i, :, None] + arange(W + 1)]``. A sample shared by overlapping windows
is stored once (windows every 10 s overlap by 230 of 241 samples).

With ``history_s = Hh > 0`` each slot also covers the ``Hh`` seconds before its start,
``[s - Hh, s + W]``, so that ``series[offset - Hh : offset]`` is the robot's recent past (the input
of the model's history encoder). A history second the robot's segment does not have (the segment
began less than ``Hh`` s before the window, or the day before is outside the build) stays NaN: the
window rows are always complete, history rows may be missing and are masked by their readers.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow as pa

from pincode.core.channels import SERIES
from pincode.core.errors import DataError
from pincode.core.sqlfiles import load_sql


@dataclass(frozen=True)
class Runs:
    """Runs of stored samples and the slot offsets into them.

    Attributes:
        robot_id: ``(n_runs,)`` object robot id of each run.
        segment_id: ``(n_runs,)`` int64.
        start_s, end_s: ``(n_runs,)`` int64 epoch seconds of the run's first and last sample.
        row_offset: ``(n_runs,)`` int64 row in ``series.npy`` of the run's first sample.
        slot_offset: ``(n_windows, N)`` int64 row of each slot's ``t = 0`` sample.
        split_rows: split -> ``(first_row, end_row)`` of its runs in ``series.npy``.
        rows: total rows.
        window_s: the window length W [s].
        history_s: seconds of history stored before each slot's start (0: none).
    """

    robot_id: np.ndarray
    segment_id: np.ndarray
    start_s: np.ndarray
    end_s: np.ndarray
    row_offset: np.ndarray
    slot_offset: np.ndarray
    split_rows: dict[str, tuple[int, int]]
    rows: int
    window_s: int = 0
    history_s: int = 0

    @cached_property
    def window_rows(self) -> np.ndarray:
        """``(rows,)`` bool: the rows some slot's window ``[t = 0, t = W]`` covers (the rows that must be complete)."""
        edges = np.zeros(self.rows + 1, dtype=np.int32)
        flat = self.slot_offset.reshape(-1)
        np.add.at(edges, flat, 1)
        np.add.at(edges, flat + self.window_s + 1, -1)
        return np.cumsum(edges[:-1]) > 0


def plan_runs(
    start_s: np.ndarray,
    split: np.ndarray,
    robot_ids: np.ndarray,
    segment_ids: np.ndarray,
    window_s: int,
    split_order: tuple[str, ...],
    history_s: int = 0,
) -> Runs:
    """Merge the slots of windows ``(n,)`` x robots ``(n, N)`` into runs, split by split.

    Each slot covers ``[s - history_s, s + window_s]``; its offset is the row of ``s`` (``t = 0``).
    """
    n, width = robot_ids.shape
    names, codes = np.unique(robot_ids.reshape(-1).astype(str), return_inverse=True)
    codes = codes.reshape(n, width).astype(np.int64)
    slot_offset = np.zeros((n, width), dtype=np.int64)
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("code", "seg", "a", "b", "off")}
    split_rows: dict[str, tuple[int, int]] = {}
    next_row = 0
    for name in split_order:
        w = np.flatnonzero(split == name)
        if w.shape[0] == 0:
            continue
        code = codes[w].reshape(-1)
        seg = segment_ids[w].reshape(-1)
        s = np.repeat(start_s[w], width)
        order = np.lexsort((s, seg, code))
        code_o, seg_o, s_o = code[order], seg[order], s[order]
        new_run = np.ones(order.shape[0], dtype=bool)
        new_run[1:] = (
            (code_o[1:] != code_o[:-1]) | (seg_o[1:] != seg_o[:-1]) | (s_o[1:] > s_o[:-1] + window_s + history_s + 1)
        )
        run_of = np.cumsum(new_run) - 1
        first = np.flatnonzero(new_run)
        last = np.r_[first[1:], order.shape[0]] - 1
        run_a, run_b = s_o[first] - history_s, s_o[last] + window_s
        lengths = run_b - run_a + 1
        offsets = next_row + np.r_[0, np.cumsum(lengths)[:-1]]
        slot = np.empty(order.shape[0], dtype=np.int64)
        slot[order] = offsets[run_of] + (s_o - run_a[run_of])
        slot_offset[w] = slot.reshape(w.shape[0], width)
        cols["code"].append(code_o[first])
        cols["seg"].append(seg_o[first])
        cols["a"].append(run_a)
        cols["b"].append(run_b)
        cols["off"].append(offsets)
        split_rows[name] = (next_row, next_row + int(lengths.sum()))
        next_row += int(lengths.sum())
    cat = {k: (np.concatenate(v) if v else np.zeros(0, np.int64)) for k, v in cols.items()}
    return Runs(
        robot_id=names[cat["code"]].astype(object),
        segment_id=cat["seg"],
        start_s=cat["a"],
        end_s=cat["b"],
        row_offset=cat["off"].astype(np.int64),
        slot_offset=slot_offset,
        split_rows=split_rows,
        rows=next_row,
        window_s=window_s,
        history_s=history_s,
    )


def write_series(con, path: Path, runs: Runs, days: dict[dt.date, list[Path]], chunk_rows: int = 1 << 20) -> None:
    """Fill ``path`` (``series.npy``, float32 ``(rows, 5)``) from the day partitions, day by day.

    Every row starts as NaN; after the fill each window row must hold finite values, which proves
    every window was filled completely and nothing non-finite was written. History rows
    (``runs.history_s > 0``) the lake does not have stay NaN.

    Raises:
        DataError: a stored row is missing or non-finite (the 1 Hz data changed under the build?).
    """
    series = np.lib.format.open_memmap(path, mode="w+", dtype=np.float32, shape=(runs.rows, 5))
    for a in range(0, runs.rows, chunk_rows):
        series[a : a + chunk_rows] = np.nan
    runs_table = pa.table(
        {
            "robot_id": pa.array(runs.robot_id.astype(str), pa.string()),
            "segment_id": runs.segment_id,
            "run_start": runs.start_s,
            "run_end": runs.end_s,
            "row_offset": runs.row_offset,
        }
    )
    con.register("runs", runs_table)
    try:
        for files in days.values():
            got = con.sql(load_sql("window_series_rows"), params={"files": [str(p) for p in files]}).fetchnumpy()
            dest = np.asarray(got["dest"], dtype=np.int64)
            if dest.size:
                series[dest] = np.column_stack([np.asarray(got[c], dtype=np.float32) for c in SERIES])
    finally:
        con.unregister("runs")
    required = runs.window_rows if runs.history_s else None
    for a in range(0, runs.rows, chunk_rows):
        block = series[a : a + chunk_rows]
        bad = ~np.isfinite(block).all(axis=1)
        if required is not None:
            bad &= required[a : a + chunk_rows]
        if bad.any():
            row = a + int(np.flatnonzero(bad)[0])
            raise DataError(
                f"series.npy row {row} is missing or non-finite after the fill "
                f"({int(bad.sum())} such rows in this block); was poses_1hz rewritten during the build?"
            )
    series.flush()
    del series

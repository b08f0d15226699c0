"""Writing one day of records and plans: Parquet (or CSV), under a temporary name, then renamed.

Pose files follow DESIGN §2: ``robot_id`` string, ``ts`` timestamp[us, UTC], ``x, y, theta, v,
omega`` float64, one robot after another, each in time order (duplicates adjacent). CSV writes ``ts`` as ISO-8601
with ``Z``. Plan files:
``robot_id, task_id, waypoint, x, y, theta, planned_ts, kind, issued_ts`` (``issued_ts``: the instant
the plan part holding the waypoint was issued, never after ``planned_ts``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from pincode.core.atomic import atomic_path
from pincode.core.channels import SERIES

TS = pa.timestamp("us", tz="UTC")
POSE_SCHEMA = pa.schema(
    [
        ("robot_id", pa.string()),
        ("ts", TS),
        ("x", pa.float64()),
        ("y", pa.float64()),
        ("theta", pa.float64()),
        ("v", pa.float64()),
        ("omega", pa.float64()),
    ]
)
PLAN_SCHEMA = pa.schema(
    [
        ("robot_id", pa.string()),
        ("task_id", pa.int64()),
        ("waypoint", pa.int32()),
        ("x", pa.float64()),
        ("y", pa.float64()),
        ("theta", pa.float64()),
        ("planned_ts", TS),
        ("kind", pa.string()),
        ("issued_ts", TS),
    ]
)


def robot_names(robots: int) -> list[str]:
    """``R000``, ``R001``, ... (at least three digits)."""
    width = max(3, len(str(robots - 1)))
    return [f"R{r:0{width}d}" for r in range(robots)]


def _strings(codes: np.ndarray, names: list[str]) -> pa.Array:
    return pa.DictionaryArray.from_arrays(pa.array(codes, pa.int32()), pa.array(names, pa.string())).cast(pa.string())


def pose_table(robot: np.ndarray, ts_us: np.ndarray, cols: dict[str, np.ndarray], names: list[str]) -> pa.Table:
    """A DESIGN §2 table from robot codes, timestamps [us since epoch] and the float columns."""
    arrays = [_strings(robot, names), pa.array(ts_us, pa.int64()).cast(TS)]
    arrays += [pa.array(cols[c], pa.float64()) for c in SERIES]
    return pa.Table.from_arrays(arrays, schema=POSE_SCHEMA)


def write_poses(table: pa.Table, path: Path, fmt: str) -> None:
    """Write a pose table atomically as Parquet or CSV."""
    with atomic_path(path) as tmp:
        if fmt == "parquet":
            pq.write_table(table, tmp, compression="zstd", row_group_size=1 << 20)
        else:
            iso = pc.strftime(table.column("ts"), format="%Y-%m-%dT%H:%M:%SZ")
            table = table.set_column(1, pa.field("ts", pa.string()), iso)
            pacsv.write_csv(table, tmp, pacsv.WriteOptions(quoting_style="none"))


def plan_table(rows: list[tuple], names: list[str], day_start_us: int, cell_xy) -> pa.Table:
    """Plans table from ``(robot, task_id, waypoint, t_s, cell, theta, kind, issued_s)`` rows (seconds of the day)."""
    if rows:
        robot, task, wp, t_s, cell, theta, kind, issued_s = (list(c) for c in zip(*rows))
    else:
        robot, task, wp, t_s, cell, theta, kind, issued_s = ([] for _ in range(8))
    x, y = cell_xy(np.array(cell, dtype=np.int64))
    heading = np.pi - np.mod(np.pi - np.array(theta, dtype=np.float64), 2.0 * np.pi)
    ts = day_start_us + np.round(np.array(t_s, dtype=np.float64) * 1e6).astype(np.int64)
    issued = day_start_us + np.floor(np.array(issued_s, dtype=np.float64) * 1e6).astype(np.int64)
    order = np.lexsort((np.array(wp), np.array(task), ts)) if rows else np.array([], dtype=np.int64)
    arrays = [
        _strings(np.array(robot, dtype=np.int32)[order], names),
        pa.array(np.array(task, dtype=np.int64)[order]),
        pa.array(np.array(wp, dtype=np.int32)[order]),
        pa.array(np.asarray(x, dtype=np.float64)[order]),
        pa.array(np.asarray(y, dtype=np.float64)[order]),
        pa.array(heading[order]),
        pa.array(ts[order], pa.int64()).cast(TS),
        pa.array(np.array(kind, dtype=object)[order], pa.string()),
        pa.array(issued[order], pa.int64()).cast(TS),
    ]
    return pa.Table.from_arrays(arrays, schema=PLAN_SCHEMA)


def write_plans(table: pa.Table, path: Path) -> None:
    """Write a plan table atomically (Parquet)."""
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")

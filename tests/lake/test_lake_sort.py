"""The day's sort: in memory (Arrow/numpy) and by DuckDB (spilling) give the same partition."""

from __future__ import annotations

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.lake.publish import sort_day
from pincode.schemas.poses import SCHEMA as POSES_SCHEMA
from tests.lake.helpers import poses_frame, write


def _shuffled_day(tmp_path):
    """Robots with ids that sort differently as text and as numbers, rows shuffled, plus duplicates."""
    frame = poses_frame("2025-01-03", robots=("r10", "r2", "R1", "r1", "é-robot", "r1 "), seconds=50).assign(v=0.5)
    frame = frame.sample(frac=1.0, random_state=0).reset_index(drop=True)
    frame = pd.concat([frame, frame.iloc[:7]], ignore_index=True)  # exact duplicates
    src = tmp_path / "src"
    write(frame.iloc[:200], src / "a_2025-01-03.parquet")
    write(frame.iloc[200:], src / "b_2025-01-03.csv")
    return src, frame


def test_memory_and_duckdb_sorts_publish_the_same_rows_in_key_order(tmp_path):
    src, frame = _shuffled_day(tmp_path)
    tables = {}
    for name, rows in (("memory", 10**9), ("duckdb", 0)):
        config = IngestConfig(memory_sort_rows=rows, row_group_rows=64, quarantine_error_fraction=1.0)
        ingest(src, tmp_path / name, config)
        path = tmp_path / name / "poses" / "date=2025-01-03" / "part-0.parquet"
        tables[name] = pq.read_table(path)
        assert pq.ParquetFile(path).metadata.num_row_groups == -(-tables[name].num_rows // 64)
    assert tables["memory"].equals(tables["duckdb"])
    got = tables["memory"].to_pandas()
    assert len(got) == frame.drop_duplicates(["robot_id", "ts"]).shape[0]
    keys = list(zip(got["robot_id"].map(lambda s: s.encode()), got["ts"]))
    assert keys == sorted(keys) and len(set(keys)) == len(keys)  # UTF-8 byte order, as DuckDB sorts


def test_sort_day_keeps_nulls_and_every_column():
    table = pa.table(
        {
            "robot_id": ["b", "a", "b", "a"],
            "ts": pa.array([3, 2, 1, 5], pa.timestamp("us", tz="UTC")),
            "x": [1.0, 2.0, 3.0, 4.0],
            "y": [0.0, 0.0, 0.0, 1.0],
            "theta": [0.1, 0.2, 0.3, 0.4],
            "v": pa.array([None, 1.0, 2.0, None], pa.float64()),
            "omega": pa.array([0.0, None, 1.0, 2.0], pa.float64()),
            "source_file": ["f2", "f1", "f1", "f2"],
        }
    )
    out = sort_day(table)
    assert out.schema.equals(POSES_SCHEMA)
    assert out["robot_id"].to_pylist() == ["a", "a", "b", "b"]
    assert [t.value for t in out["ts"]] == [2, 5, 1, 3]
    assert out["x"].to_pylist() == [2.0, 4.0, 3.0, 1.0]
    assert out["v"].to_pylist() == [1.0, None, 2.0, None]
    assert out["omega"].to_pylist() == [None, 2.0, 1.0, 0.0]
    assert out["source_file"].to_pylist() == ["f1", "f2", "f1", "f2"]
    assert sort_day(table.slice(0, 0)).num_rows == 0
    assert out["y"].to_pylist() == [0.0, 1.0, 0.0, 0.0]  # every column moves with its row
    assert out["theta"].to_pylist() == [0.2, 0.4, 0.3, 0.1]

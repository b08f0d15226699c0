"""The dataset timing hook the benchmark calls, on a tiny synthetic lake."""

import numpy as np
import pyarrow.parquet as pq

from pincode.data.bench import bench_case
from pincode.data.config import DatasetConfig
from pincode.data.synthetic import write_synthetic_lake


def test_synthetic_lake_is_deterministic_and_in_the_lake_layout(tmp_path):
    rows = write_synthetic_lake(tmp_path / "a", days=1, robots=2, seed=3)
    write_synthetic_lake(tmp_path / "b", days=1, robots=2, seed=3)
    a = pq.read_table(next((tmp_path / "a" / "poses").glob("date=*/part-0.parquet")))
    b = pq.read_table(next((tmp_path / "b" / "poses").glob("date=*/part-0.parquet")))
    assert a.equals(b) and a.num_rows == rows
    assert 0.9 * 2 * 86400 < rows < 2 * 86400
    theta = a["theta"].to_numpy()
    assert np.all(np.abs(theta) <= np.pi)


def test_bench_case_reports_stages_and_memory(tmp_path):
    case = bench_case(days=1, robots=3, workdir=tmp_path, config=DatasetConfig(top_n=2, train_fraction=1.0))
    assert case["days"] == 1 and case["robots"] == 3 and case["rows"] > 0
    assert set(case["seconds"]) >= {"resample", "select", "series", "write", "total"}
    assert all(v >= 0 for v in case["seconds"].values())
    assert case["peak_rss_mb"] > 50 and case["windows"]["train"] > 0 and case["bytes"] > 0

"""The synthetic raw-pose lake the dataset tests build on: deterministic, in the lake layout."""

import numpy as np
import pyarrow.parquet as pq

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

"""The dataset timing hook the pipeline bench calls (a child process), on a tiny synthetic lake."""

from pincode.bench.dataset import time_build
from pincode.data.config import DatasetConfig
from pincode.data.synthetic import write_synthetic_lake


def test_time_build_reports_stages_and_memory(tmp_path):
    rows = write_synthetic_lake(tmp_path / "lake", days=1, robots=3, seed=0)
    result = time_build(tmp_path / "lake", tmp_path / "datasets", DatasetConfig(top_n=2, train_fraction=1.0))
    assert rows > 0 and result["built"] and result["rows"] > 0
    assert set(result["seconds"]) >= {"resample", "select", "series", "write", "total"}
    assert all(v >= 0 for v in result["seconds"].values())
    assert result["peak_rss_mb"] > 50 and result["windows"]["train"] > 0 and result["bytes"] > 0

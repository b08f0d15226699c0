"""``pincode.lake.day_rows``: a published day's rows counted from its Parquet footers."""

from __future__ import annotations

import numpy as np
import pytest

from pincode.core.errors import ConfigError, DataError
from pincode.lake.day_rows import DayRows, day_rows
from pincode.lake.ingest import ingest
from pincode.lake.views import open_lake
from tests.lake.helpers import poses_frame, write


@pytest.fixture
def lake(tmp_path, config):
    """Two days: 2025-01-01 clean (2 robots x 20 s), 2025-01-02 with one non-finite and one too-fast row."""
    write(poses_frame("2025-01-01"), tmp_path / "src" / "poses_2025-01-01.parquet")
    bad = poses_frame("2025-01-02")
    bad.loc[1, "x"] = np.nan
    bad.loc[2, "v"] = 50.0
    write(bad, tmp_path / "src" / "poses_2025-01-02.parquet")
    ingest(tmp_path / "src", tmp_path / "lake", config)
    return tmp_path / "lake"


def test_footer_counts_match_the_lake_views(lake):
    con = open_lake(lake)
    for day in ("2025-01-01", "2025-01-02"):
        kept = con.execute("select count(*) from poses where date = ?::DATE", [day]).fetchall()[0][0]
        rejected = con.execute("select count(*) from quarantine where date = ?::DATE", [day]).fetchall()[0][0]
        assert day_rows(lake, day) == DayRows(day=day, poses_rows=kept, quarantine_rows=rejected)
    assert day_rows(lake, "2025-01-01") == DayRows("2025-01-01", 40, 0)
    assert day_rows(lake, "2025-01-02") == DayRows("2025-01-02", 38, 2)


def test_a_day_without_partitions_has_no_rows_and_hidden_files_are_skipped(lake):
    assert day_rows(lake, "2025-01-09") == DayRows("2025-01-09", 0, 0)
    (lake / "poses" / "date=2025-01-01" / ".part-0.parquet.tmp.parquet").write_bytes(b"not parquet")
    assert day_rows(lake, "2025-01-01").poses_rows == 40


def test_a_bad_day_or_an_unreadable_file_is_named(lake):
    with pytest.raises(ConfigError, match="'2025-13-01'"):
        day_rows(lake, "2025-13-01")
    broken = lake / "poses" / "date=2025-01-01" / "part-9.parquet"
    broken.write_bytes(b"PAR1 truncated")
    with pytest.raises(DataError, match="part-9.parquet"):
        day_rows(lake, "2025-01-01")

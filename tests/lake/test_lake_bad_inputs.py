"""Every bad-input case of issue 3: the named reason in quarantine, a log line, good rows kept,
other days untouched."""

from __future__ import annotations

import gzip
import logging

import numpy as np
import pandas as pd
import pytest

from pincode.lake.catalog import open_catalog
from pincode.lake.ingest import ingest
from pincode.lake.views import open_lake
from tests.lake.helpers import lake_bytes, poses_frame, write


def _quarantine(lake, where: str = "true") -> list[tuple]:
    con = open_lake(lake)
    try:
        return con.sql(
            f"select rule, action, file_row, source_file from quarantine where {where} "
            "order by source_file, file_row nulls first"
        ).fetchall()
    finally:
        con.close()


def _count(lake, table: str = "poses", where: str = "true") -> int:
    con = open_lake(lake)
    try:
        return con.sql(f"select count(*) from {table} where {where}").fetchall()[0][0]
    finally:
        con.close()


def _file_status(lake, name: str) -> tuple:
    con = open_catalog(lake)
    try:
        return con.execute(
            "select status, reason, rows_in, rows_kept, rows_duplicate, rows_quarantined, warnings "
            "from files where path like ? order by ingested_at",
            [f"%/{name}"],
        ).fetchall()[-1]
    finally:
        con.close()


@pytest.fixture
def good_day(tmp_path):
    """A source with one good day (2025-01-02, 2 robots x 20 s) that every case ingests beside its bad file."""
    src = tmp_path / "src"
    write(poses_frame("2025-01-02"), src / "poses_2025-01-02.parquet")
    return src


def _assert_good_day_kept(lake):
    assert _count(lake, where="date = DATE '2025-01-02'") == 40


def test_truncated_parquet(tmp_path, good_day, config, caplog):
    path = write(poses_frame("2025-01-03"), good_day / "poses_2025-01-03.parquet")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with caplog.at_level(logging.WARNING, "pincode.lake"):
        summary = ingest(good_day, tmp_path / "lake", config)
    assert _quarantine(tmp_path / "lake", "rule like 'file_%'") == [("file_truncated", "quarantined", None, str(path))]
    assert "poses_2025-01-03.parquet: quarantined whole file: file_truncated" in caplog.text
    assert summary.files_quarantined == 1 and summary.quarantined_by_rule == {"file_truncated": 1}
    assert _file_status(tmp_path / "lake", path.name)[0] == "quarantined"
    _assert_good_day_kept(tmp_path / "lake")
    assert summary.days_published == ("2025-01-02",)


def test_csv_renamed_parquet(tmp_path, good_day, config, caplog):
    path = good_day / "poses_2025-01-03.parquet"
    poses_frame("2025-01-03").to_csv(path, index=False)
    with caplog.at_level(logging.WARNING, "pincode.lake"):
        ingest(good_day, tmp_path / "lake", config)
    assert _quarantine(tmp_path / "lake", "rule like 'file_%'") == [
        ("file_wrong_format", "quarantined", None, str(path))
    ]
    status, reason, *_ = _file_status(tmp_path / "lake", path.name)
    assert status == "quarantined" and "looks like text" in reason
    assert "file_wrong_format" in caplog.text
    _assert_good_day_kept(tmp_path / "lake")


@pytest.mark.parametrize(
    "name,content",
    [
        ("poses_2025-01-03.parquet", b""),
        ("poses_2025-01-03.csv", b""),
        ("poses_2025-01-03.csv", b"robot_id,ts,x,y,theta\n"),
    ],
)
def test_empty_file(tmp_path, good_day, config, caplog, name, content):
    (good_day / name).write_bytes(content)
    with caplog.at_level(logging.WARNING, "pincode.lake"):
        ingest(good_day, tmp_path / "lake", config)
    assert [r[0] for r in _quarantine(tmp_path / "lake", "rule like 'file_%'")] == ["file_empty"]
    assert "file_empty" in caplog.text
    _assert_good_day_kept(tmp_path / "lake")


@pytest.mark.parametrize("suffix", ["parquet", "csv.gz"])
def test_missing_or_renamed_theta(tmp_path, good_day, config, caplog, suffix):
    frame = poses_frame("2025-01-03").rename(columns={"theta": "Theta"})
    path = write(frame, good_day / f"poses_2025-01-03.{suffix}")
    with caplog.at_level(logging.WARNING, "pincode.lake"):
        ingest(good_day, tmp_path / "lake", config)
    assert [r[0] for r in _quarantine(tmp_path / "lake", "rule like 'file_%'")] == ["file_missing_columns"]
    reason = _file_status(tmp_path / "lake", path.name)[1]
    assert "missing required column(s) theta" in reason and "case-sensitive" in reason
    _assert_good_day_kept(tmp_path / "lake")


def test_extra_column_is_ignored_with_a_warning(tmp_path, good_day, config, caplog):
    frame = poses_frame("2025-01-03")
    frame["battery_pct"] = 80.0
    path = write(frame, good_day / "poses_2025-01-03.csv")
    with caplog.at_level(logging.WARNING, "pincode.lake"):
        ingest(good_day, tmp_path / "lake", config)
    assert "ignoring extra column(s) battery_pct" in caplog.text
    assert _count(tmp_path / "lake", where="date = DATE '2025-01-03'") == 40
    assert _file_status(tmp_path / "lake", path.name)[6] == "ignored extra column(s) battery_pct"
    con = open_lake(tmp_path / "lake")
    assert "battery_pct" not in con.sql("select * from poses").columns


@pytest.mark.parametrize("suffix", ["parquet", "csv"])
def test_x_as_text(tmp_path, good_day, config, caplog, suffix):
    frame = poses_frame("2025-01-03")
    frame["x"] = frame["x"].astype(str)
    frame.loc[[3, 25], "x"] = ["3.0 m", "n/a"]
    path = write(frame, good_day / f"poses_2025-01-03.{suffix}")
    with caplog.at_level(logging.WARNING, "pincode.lake"):
        ingest(good_day, tmp_path / "lake", config)
    assert _quarantine(tmp_path / "lake", "rule = 'not_numeric'") == [
        ("not_numeric", "quarantined", 3, str(path)),
        ("not_numeric", "quarantined", 25, str(path)),
    ]
    assert "not_numeric 2" in caplog.text
    assert _count(tmp_path / "lake", where="date = DATE '2025-01-03'") == 38
    _assert_good_day_kept(tmp_path / "lake")


def test_epoch_milliseconds_caught_by_the_timestamp_range(tmp_path, good_day, config, caplog):
    frame = poses_frame("2025-01-03")
    seconds = frame["ts"].astype("int64") / 1e6
    frame["ts"] = seconds.round(3).astype(str)
    frame.loc[[0, 1], "ts"] = (seconds[[0, 1]] * 1000).astype(np.int64).astype(str)  # two rows in milliseconds
    path = write(frame, good_day / "poses_2025-01-03.csv")
    with caplog.at_level(logging.WARNING, "pincode.lake"):
        ingest(good_day, tmp_path / "lake", config)
    rows = _quarantine(tmp_path / "lake", "rule like 'ts_%'")
    assert rows == [("ts_in_future", "quarantined", 0, str(path)), ("ts_in_future", "quarantined", 1, str(path))]
    assert "ts_in_future 2" in caplog.text
    assert _count(tmp_path / "lake", where="date = DATE '2025-01-03'") == 38


def test_nan_and_inf(tmp_path, good_day, config):
    frame = poses_frame("2025-01-03")
    frame.loc[2, "x"] = np.nan
    frame.loc[4, "y"] = np.inf
    frame.loc[6, "theta"] = -np.inf
    frame.loc[8, "v"] = np.inf
    frame.loc[10, "omega"] = np.nan  # a missing odometry sample is allowed: stored as null
    write(frame, good_day / "poses_2025-01-03.parquet")
    ingest(good_day, tmp_path / "lake", config)
    assert [(r[0], r[2]) for r in _quarantine(tmp_path / "lake", "rule = 'not_finite'")] == [
        ("not_finite", 2),
        ("not_finite", 4),
        ("not_finite", 6),
        ("not_finite", 8),
    ]
    assert _count(tmp_path / "lake", where="date = DATE '2025-01-03'") == 36
    assert _count(tmp_path / "lake", where="omega is null") == 1


def test_out_of_order_and_duplicate_timestamps(tmp_path, good_day, config):
    frame = poses_frame("2025-01-03")
    conflict = frame.iloc[[7]].assign(x=99.0)  # same key, different values -> both quarantined
    dup = frame.iloc[[5, 30]]  # exact duplicates -> dropped and counted
    frame = pd.concat([frame.iloc[::-1], dup, conflict], ignore_index=True)  # reversed: out of order
    path = write(frame, good_day / "poses_2025-01-03.parquet")
    ingest(good_day, tmp_path / "lake", config)
    con = open_lake(tmp_path / "lake")
    rows = con.sql("select robot_id, ts from poses where date = DATE '2025-01-03'").fetchall()
    assert rows == sorted(rows) and len(rows) == len(set(rows)) == 39
    q = con.sql("select rule, action, count(*) from quarantine group by all order by 1").fetchall()
    assert q == [("conflicting_duplicate", "quarantined", 2), ("duplicate_exact", "dropped", 2)]
    status = _file_status(tmp_path / "lake", path.name)
    assert status[2:6] == (43, 39, 2, 2)


def test_same_file_twice_under_another_name(tmp_path, good_day, config, caplog):
    write(poses_frame("2025-01-03"), good_day / "poses_2025-01-03.parquet")
    ingest(good_day, tmp_path / "lake", config)
    before = lake_bytes(tmp_path / "lake")
    (good_day / "copy_of_poses_2025-01-03.parquet").write_bytes((good_day / "poses_2025-01-03.parquet").read_bytes())
    with caplog.at_level(logging.WARNING, "pincode.lake"):
        summary = ingest(good_day, tmp_path / "lake", config)
    assert summary.files_duplicate == 1 and summary.files_new == 0 and summary.days_published == ()
    assert "same content as" in caplog.text
    assert lake_bytes(tmp_path / "lake") == before
    status, reason, *_ = _file_status(tmp_path / "lake", "copy_of_poses_2025-01-03.parquet")
    assert status == "duplicate" and reason.endswith("poses_2025-01-03.parquet")


def test_late_file_merges_into_an_ingested_day(tmp_path, good_day, config):
    write(poses_frame("2025-01-03", robots=("r1", "r2")), good_day / "poses_2025-01-03.parquet")
    ingest(good_day, tmp_path / "lake", config)
    before = lake_bytes(tmp_path / "lake")
    late = poses_frame("2025-01-03", robots=("r3",), start_s=0)
    overlap = poses_frame("2025-01-03", robots=("r1", "r2")).iloc[[0]]  # a row the lake already has
    write(pd.concat([late, overlap]), good_day / "late" / "poses_2025-01-03.csv.gz")
    summary = ingest(good_day, tmp_path / "lake", config)
    assert summary.days_published == ("2025-01-03",)
    after = lake_bytes(tmp_path / "lake")
    assert after["poses/date=2025-01-02/part-0.parquet"] == before["poses/date=2025-01-02/part-0.parquet"]
    con = open_lake(tmp_path / "lake")
    assert con.sql(
        "select robot_id, count(*) from poses where date = DATE '2025-01-03' group by 1 order by 1"
    ).fetchall() == [("r1", 20), ("r2", 20), ("r3", 20)]
    assert con.sql("select rule, source_file like '%.csv.gz' from quarantine").fetchall() == [("duplicate_exact", True)]


def test_gzip_truncated_csv(tmp_path, good_day, config):
    path = good_day / "poses_2025-01-03.csv.gz"
    data = gzip.compress(poses_frame("2025-01-03", seconds=2000).to_csv(index=False).encode())
    path.write_bytes(data[: len(data) - 50])
    ingest(good_day, tmp_path / "lake", config)
    assert [r[0] for r in _quarantine(tmp_path / "lake")] in (["file_truncated"], ["file_unreadable"])
    assert _count(tmp_path / "lake", where="date = DATE '2025-01-03'") == 0
    _assert_good_day_kept(tmp_path / "lake")


def test_same_content_twice_in_one_delivery(tmp_path, good_day, config):
    path = write(poses_frame("2025-01-03"), good_day / "a" / "poses_2025-01-03.parquet")
    (good_day / "b").mkdir()
    (good_day / "b" / "poses_2025-01-03.parquet").write_bytes(path.read_bytes())
    summary = ingest(good_day, tmp_path / "lake", config)
    assert (summary.files_new, summary.files_duplicate, summary.rows_duplicate) == (2, 1, 0)
    assert _count(tmp_path / "lake", where="date = DATE '2025-01-03'") == 40
    assert _quarantine(tmp_path / "lake") == []


def test_sentinel_coordinates_are_outside_the_default_site_bounds(tmp_path, good_day, config):
    """The simulator's corrupt rows (x = 1e6) must not reach the lake with default settings."""
    frame = poses_frame("2025-01-03")
    frame.loc[3, "x"] = 1.0e6
    frame.loc[9, "y"] = -2.0e4
    write(frame, good_day / "poses_2025-01-03.parquet")
    ingest(good_day, tmp_path / "lake", config)
    assert [(r[0], r[2]) for r in _quarantine(tmp_path / "lake", "rule = 'outside_site_bounds'")] == [
        ("outside_site_bounds", 3),
        ("outside_site_bounds", 9),
    ]
    assert _count(tmp_path / "lake", where="date = DATE '2025-01-03'") == 38

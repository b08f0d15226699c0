"""Row accounting, idempotence, changed files, crash recovery and thresholds of the day publish."""

from __future__ import annotations

import datetime as dt
import os

import numpy as np
import pandas as pd
import pytest

from pincode.core.errors import DataError
from pincode.lake import publish
from pincode.lake.catalog import open_catalog
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.lake.views import open_lake
from tests.lake.helpers import lake_bytes, poses_frame, write


def _mixed_source(src):
    """Three days; day 3 spread over two files with bad rows, duplicates and a conflict."""
    write(poses_frame("2025-01-01"), src / "poses_2025-01-01.parquet")
    write(poses_frame("2025-01-02", controls=False), src / "poses_2025-01-02.csv")
    bad = poses_frame("2025-01-03")
    bad.loc[1, "x"] = np.nan
    bad.loc[2, "v"] = 50.0  # |v| above the physical limit
    bad = pd.concat([bad, bad.iloc[[3, 4]], bad.iloc[[5]].assign(y=-1.0)], ignore_index=True)
    write(bad, src / "poses_2025-01-03.parquet")
    write(poses_frame("2025-01-03", robots=("r9",)), src / "extra" / "fleet_b_2025-01-03.csv.gz")
    return src


def _catalog(lake, query, params=None):
    con = open_catalog(lake)
    try:
        return con.execute(query, params or []).fetchall()
    finally:
        con.close()


def test_row_accounting_per_file_and_lake(tmp_path, config):
    src = _mixed_source(tmp_path / "src")
    summary = ingest(src, tmp_path / "lake", config)
    rows = _catalog(
        tmp_path / "lake",
        "select path, rows_in, rows_kept, rows_duplicate, rows_quarantined, status from files order by path",
    )
    for path, rows_in, kept, dup, quar, status in rows:
        assert rows_in == kept + dup + quar, path
        assert status == "ingested"
    by_name = {os.path.basename(r[0]): r[1:5] for r in rows}
    assert by_name["poses_2025-01-03.parquet"] == (43, 37, 2, 4)  # nan, v limit, 2 conflicting
    assert by_name["fleet_b_2025-01-03.csv.gz"] == (20, 20, 0, 0)
    assert by_name["poses_2025-01-02.csv"] == (40, 40, 0, 0)
    landing = 40 + 40 + 43 + 20
    con = open_lake(tmp_path / "lake")
    kept = con.sql("select count(*) from poses").fetchall()[0][0]
    rejected = con.sql("select count(*) from quarantine").fetchall()[0][0]
    assert kept + rejected == landing == summary.rows_in
    assert (summary.rows_kept, summary.rows_duplicate, summary.rows_quarantined) == (137, 2, 4)
    assert summary.quarantined_by_rule == {"conflicting_duplicate": 2, "not_finite": 1, "v_above_limit": 1}
    assert con.sql("select count(*) from poses where date = DATE '2025-01-02' and v is null").fetchall()[0][0] == 40


def test_ingest_twice_is_a_noop_and_output_is_byte_deterministic(tmp_path, config):
    src = _mixed_source(tmp_path / "src")
    ingest(src, tmp_path / "lake", config)
    first = lake_bytes(tmp_path / "lake")
    summary = ingest(src, tmp_path / "lake", config)
    assert summary.files_unchanged == 4 and summary.files_new == 0 and summary.days_published == ()
    assert lake_bytes(tmp_path / "lake") == first
    ingest(src, tmp_path / "other", config)  # a fresh lake: the same poses bytes (quarantine names its run)
    other = lake_bytes(tmp_path / "other")
    assert {k: v for k, v in other.items() if k.startswith("poses/")} == {
        k: v for k, v in first.items() if k.startswith("poses/")
    }
    query = "select * exclude (run_id) from quarantine order by all"
    assert open_lake(tmp_path / "other").sql(query).fetchall() == open_lake(tmp_path / "lake").sql(query).fetchall()


def test_changed_file_replaces_that_day_only(tmp_path, config):
    src = _mixed_source(tmp_path / "src")
    ingest(src, tmp_path / "lake", config)
    before = lake_bytes(tmp_path / "lake")
    write(poses_frame("2025-01-02", robots=("r1",), seconds=5), src / "poses_2025-01-02.csv")
    summary = ingest(src, tmp_path / "lake", config)
    assert summary.files_changed == 1 and summary.days_published == ("2025-01-02",)
    after = lake_bytes(tmp_path / "lake")
    changed = {k for k in before if before[k] != after.get(k)}
    assert changed == {"poses/date=2025-01-02/part-0.parquet"}
    con = open_lake(tmp_path / "lake")
    assert con.sql("select count(*) from poses where date = DATE '2025-01-02'").fetchall()[0][0] == 5
    statuses = _catalog(
        tmp_path / "lake", "select status from files where path like '%poses_2025-01-02.csv' order by ingested_at"
    )
    assert [s[0] for s in statuses] == ["superseded", "ingested"]


def test_changed_file_that_is_rejected_keeps_the_previous_version(tmp_path, config):
    src = tmp_path / "src"
    path = write(poses_frame("2025-01-01"), src / "poses_2025-01-01.parquet")
    ingest(src, tmp_path / "lake", config)
    before = lake_bytes(tmp_path / "lake")
    path.write_bytes(path.read_bytes()[:100])  # re-delivered truncated
    summary = ingest(src, tmp_path / "lake", config)
    assert summary.files_quarantined == 1 and summary.files_changed == 0 and summary.days_published == ()
    assert {k: v for k, v in lake_bytes(tmp_path / "lake").items() if k.startswith("poses/")} == before
    statuses = _catalog(tmp_path / "lake", "select status from files order by ingested_at")
    assert [s[0] for s in statuses] == ["ingested", "quarantined"]


def test_changed_file_moving_to_another_day_removes_the_old_day(tmp_path, config):
    src = tmp_path / "src"
    write(poses_frame("2025-01-01"), src / "fleet.csv")
    ingest(src, tmp_path / "lake", config)
    write(poses_frame("2025-01-05"), src / "fleet.csv")
    summary = ingest(src, tmp_path / "lake", config)
    assert summary.days_published == ("2025-01-05",) and summary.days_removed == ("2025-01-01",)
    assert not (tmp_path / "lake" / "poses" / "date=2025-01-01").exists()
    assert _catalog(tmp_path / "lake", "select date from partitions") == [(dt.date(2025, 1, 5),)]


def test_crash_between_staging_and_publish_keeps_old_state_and_rerun_converges(tmp_path, config, monkeypatch):
    src = _mixed_source(tmp_path / "src")
    ingest(src, tmp_path / "lake", config)
    old = lake_bytes(tmp_path / "lake")
    late = poses_frame("2025-01-02", robots=("r7",))
    write(late, src / "late_2025-01-02.parquet")
    write(poses_frame("2025-01-04"), src / "poses_2025-01-04.parquet")

    def crash(day, staged):
        assert (staged / "poses" / f"date={day}" / "part-0.parquet").is_file()  # staged and verified
        raise KeyboardInterrupt("power cut")

    monkeypatch.setattr(publish, "before_swap", crash)
    with pytest.raises(KeyboardInterrupt):
        ingest(src, tmp_path / "lake", config)
    assert lake_bytes(tmp_path / "lake") == old  # nothing half-published
    con = open_lake(tmp_path / "lake")
    assert con.sql("select count(*) from poses").fetchall()[0][0] == 137  # previous state readable
    monkeypatch.setattr(publish, "before_swap", lambda day, staged: None)
    summary = ingest(src, tmp_path / "lake", config)
    assert summary.days_published == ("2025-01-02", "2025-01-04")
    clean = tmp_path / "clean"
    ingest(src, clean, config)
    assert set(lake_bytes(tmp_path / "lake")) == set(lake_bytes(clean))
    con = open_lake(tmp_path / "lake")
    other = open_lake(clean)
    query = "select robot_id, ts, x, y, theta, v, omega from poses order by all"
    assert con.sql(query).fetchall() == other.sql(query).fetchall()
    assert not (tmp_path / "lake" / ".staging").exists()
    assert _catalog(tmp_path / "lake", "select count(*) from dirty_days") == [(0,)]


def test_crash_after_swap_before_catalog_is_repaired(tmp_path, config, monkeypatch):
    src = _mixed_source(tmp_path / "src")
    real = publish.publish_day
    calls = []

    def swap_then_die(*args, **kwargs):
        result = real(*args, **kwargs)
        calls.append(result.day)
        if len(calls) == 2:
            raise KeyboardInterrupt("crash after the swap")
        return result

    monkeypatch.setattr("pincode.lake.ingest.publish_day", swap_then_die)
    with pytest.raises(KeyboardInterrupt):
        ingest(src, tmp_path / "lake", config)
    monkeypatch.setattr("pincode.lake.ingest.publish_day", real)
    summary = ingest(src, tmp_path / "lake", config)
    assert summary.files_new == 0 and summary.days_published == ("2025-01-02", "2025-01-03")
    ingest(src, tmp_path / "clean", config)
    poses = lambda lake: {k: v for k, v in lake_bytes(lake).items() if k.startswith("poses/")}  # noqa: E731
    assert poses(tmp_path / "lake") == poses(tmp_path / "clean")
    statuses = _catalog(tmp_path / "lake", "select distinct status from files")
    assert statuses == [("ingested",)]


def test_error_threshold_fails_and_publishes_nothing(tmp_path):
    src = tmp_path / "src"
    frame = poses_frame("2025-01-01")
    frame.loc[:9, "x"] = np.inf  # 10 of 40 rows bad: 25%
    write(frame, src / "poses_2025-01-01.parquet")
    strict = IngestConfig(quarantine_warn_fraction=0.01, quarantine_error_fraction=0.2)
    with pytest.raises(
        DataError, match=r"10 of 40 rows \(25.00%\) broke row rules.*not_finite 10.*nothing was published"
    ):
        ingest(src, tmp_path / "lake", strict)
    assert lake_bytes(tmp_path / "lake") == {}
    assert _catalog(tmp_path / "lake", "select count(*) from files") == [(0,)]
    assert _catalog(tmp_path / "lake", "select status from runs") == [("failed",)]
    lenient = IngestConfig(quarantine_warn_fraction=0.01, quarantine_error_fraction=0.3)
    summary = ingest(src, tmp_path / "lake", lenient)
    assert summary.rows_kept == 30 and any("quarantine_warn_fraction" in w for w in summary.warnings)


def test_file_error_threshold(tmp_path):
    src = tmp_path / "src"
    write(poses_frame("2025-01-01"), src / "poses_2025-01-01.parquet")
    (src / "poses_2025-01-02.parquet").write_bytes(b"")
    with pytest.raises(DataError, match="1 of 2 new files"):
        ingest(src, tmp_path / "lake", IngestConfig(file_error_fraction=0.4))


def test_month_range_selects_files_and_bounds_undated_names(tmp_path, config):
    src = tmp_path / "src"
    write(poses_frame("2025-01-31"), src / "poses_2025-01-31.parquet")
    write(poses_frame("2025-02-01"), src / "poses_2025-02-01.parquet")
    write(pd.concat([poses_frame("2025-02-02"), poses_frame("2025-03-02", robots=("r5",))]), src / "dump.csv")
    summary = ingest(src, tmp_path / "lake", config, start="2025-02-01", end="2025-02-28")
    assert summary.files_seen == 2
    assert summary.days_published == ("2025-02-01", "2025-02-02")
    assert summary.quarantined_by_rule == {"ts_outside_declared_range": 20}


def test_small_chunks_give_the_same_lake(tmp_path):
    """Reading 7 rows at a time (days split across chunks, a file spanning midnight) changes nothing."""
    src = tmp_path / "src"
    frame = pd.concat([poses_frame("2025-01-01", start_s=86_390), poses_frame("2025-01-03")], ignore_index=True)
    frame.loc[frame.index[5], "x"] = np.nan
    write(frame, src / "fleet.csv")
    big = ingest(src, tmp_path / "big", IngestConfig(quarantine_error_fraction=1.0))
    small = ingest(src, tmp_path / "small", IngestConfig(quarantine_error_fraction=1.0, chunk_rows=7))
    assert big.days_published == small.days_published == ("2025-01-01", "2025-01-02", "2025-01-03")
    query = "select robot_id, ts, x, y, theta, v, omega from poses order by all"
    assert open_lake(tmp_path / "big").sql(query).fetchall() == open_lake(tmp_path / "small").sql(query).fetchall()
    rows = open_lake(tmp_path / "small").sql("select file_row from quarantine").fetchall()
    assert rows == [(5,)]


def test_publish_retries_once_when_duckdb_runs_out_of_memory(tmp_path, config, monkeypatch, caplog):
    import duckdb

    real = publish._classify
    calls = []

    def first_fails(*args):
        calls.append(args[-2:])
        if len(calls) == 1:
            raise duckdb.OutOfMemoryException("Out of Memory Error: could not allocate block")
        return real(*args)

    monkeypatch.setattr(publish, "_classify", first_fails)
    write(poses_frame("2025-01-01"), tmp_path / "src" / "poses_2025-01-01.parquet")
    summary = ingest(tmp_path / "src", tmp_path / "lake", config)
    assert summary.rows_kept == 40
    assert calls == [(2, 2048), (1, 4096)]
    assert "retrying with 4096 MiB and 1 thread" in caplog.text

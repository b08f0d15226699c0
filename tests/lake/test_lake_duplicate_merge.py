"""Copies of one key that differ only where one has a null are merged (``duplicate_merged``), not
quarantined; copies that disagree on a value stay ``conflicting_duplicate``; the accounting adds up."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pincode.cli.sql import run_query
from pincode.core.sqlfiles import load_sql
from pincode.lake.catalog import open_catalog
from pincode.lake.ingest import ingest
from pincode.lake.views import open_lake
from tests.lake.helpers import poses_frame, write

DAY = "2025-01-03"


def _key(con, robot: str, second: int):
    """``(x, y, theta, v, omega)`` (theta wrapped, rounded to 1e-9) of every published pose of ``robot`` at ``DAY`` +
    ``second``."""
    return con.execute(
        "select x, y, round(theta, 9), v, omega from poses where robot_id = $r and ts = $ts",
        {"r": robot, "ts": pd.Timestamp(DAY, tz="UTC") + pd.Timedelta(seconds=second)},
    ).fetchall()


def _quarantine(con):
    return con.sql(
        "select rule, action, robot_id, epoch(ts)::bigint % 86400 as s, v, omega, source_file "
        "from quarantine order by rule, robot_id, s, source_file, file_row"
    ).fetchall()


def test_a_pose_delivered_twice_with_and_without_odometry_is_kept_once_with_the_value(tmp_path, config):
    frame = poses_frame(DAY)  # r2 moves at v = 1 m/s, omega = 0
    first = frame.assign(v=np.where(frame.index == 25, np.nan, frame["v"]))  # r2 at 5 s: v missing
    write(first, tmp_path / "src" / "a" / f"poses_{DAY}.parquet")
    write(frame.iloc[[25]], tmp_path / "src" / "b" / f"poses_{DAY}.csv")  # the same pose, with v
    summary = ingest(tmp_path / "src", tmp_path / "lake", config)
    con = open_lake(tmp_path / "lake")
    assert _key(con, "r2", 5) == [(5.0, 1.0, 0.1, 1.0, 0.0)]
    assert con.sql("select count(*) from poses").fetchall() == [(40,)]
    ((rule, action, robot, second, v, omega, source),) = _quarantine(con)
    assert (rule, action, robot, second, v, omega) == ("duplicate_merged", "dropped", "r2", 5, 1.0, 0.0)
    assert source.endswith(".csv")  # the earliest copy (path a/...) is the kept one
    assert (
        summary.rows_in,
        summary.rows_kept,
        summary.rows_duplicate,
        summary.rows_merged,
        summary.rows_quarantined,
    ) == (41, 40, 1, 1, 0)
    assert summary.quarantined_by_rule == {}


def test_null_null_value_triple_merges_into_one_row(tmp_path, config):
    frame = poses_frame(DAY)
    copies = pd.concat(
        [
            frame.iloc[[27]].assign(v=np.nan),  # v missing
            frame.iloc[[27]].assign(v=np.nan, omega=np.nan),  # v and omega missing
            frame.iloc[[27]],
        ]
    )  # complete
    write(pd.concat([frame.drop(index=27), copies]), tmp_path / "src" / f"poses_{DAY}.parquet")
    summary = ingest(tmp_path / "src", tmp_path / "lake", config)
    con = open_lake(tmp_path / "lake")
    assert _key(con, "r2", 7) == [(7.0, 1.0, 0.1, 1.0, 0.0)]
    assert [(r[0], r[1], r[3], r[4], r[5]) for r in _quarantine(con)] == [
        ("duplicate_merged", "dropped", 7, None, None),
        ("duplicate_merged", "dropped", 7, 1.0, 0.0),
    ]
    assert (summary.rows_kept, summary.rows_duplicate, summary.rows_merged, summary.rows_quarantined) == (40, 2, 2, 0)


def test_copies_that_disagree_on_a_value_stay_quarantined(tmp_path, config):
    frame = poses_frame(DAY)
    bad = pd.concat(
        [
            frame.iloc[[21]].assign(v=np.nan, x=99.0),  # null v, but x differs
            frame.iloc[[22]].assign(v=2.0),  # v 1.0 against 2.0
            frame.iloc[[23]].assign(v=np.nan),
            frame.iloc[[23]].assign(v=3.0),  # null, 1.0 and 3.0
        ]
    )
    write(pd.concat([frame, bad]), tmp_path / "src" / f"poses_{DAY}.parquet")
    summary = ingest(tmp_path / "src", tmp_path / "lake", config)
    con = open_lake(tmp_path / "lake")
    for second in (1, 2, 3):
        assert _key(con, "r2", second) == []
    rejected = [(r[0], r[1], r[3]) for r in _quarantine(con)]
    assert (
        rejected
        == [("conflicting_duplicate", "quarantined", 1)] * 2
        + [("conflicting_duplicate", "quarantined", 2)] * 2
        + [("conflicting_duplicate", "quarantined", 3)] * 3
    )
    assert (summary.rows_kept, summary.rows_duplicate, summary.rows_merged, summary.rows_quarantined) == (37, 0, 0, 7)
    assert summary.quarantined_by_rule == {"conflicting_duplicate": 7}


def test_row_accounting_adds_up_with_exact_merged_and_conflicting_copies(tmp_path, config):
    frame = poses_frame(DAY, robots=("r1", "r2", "r3"))  # 60 rows; r2 v = 1, r3 v = 2
    extra = pd.concat(
        [
            frame.iloc[[3]],  # exact copy (r1)               -> 1 exact
            frame.iloc[[24]].assign(v=np.nan),  # r2 at 4 s without v           -> 1 merged
            frame.iloc[[45]].assign(omega=np.nan),  # r3 at 5 s: two copies lacking  -> 2 merged
            frame.iloc[[45]].assign(v=np.nan, omega=np.nan),  #   odometry
            frame.iloc[[46]].assign(v=2.5),  # r3 at 6 s: v disagrees         -> 2 conflicting
            frame.iloc[[47]].assign(x=np.inf),  # a row rule (not_finite): its key stays single
        ]
    )
    lake = tmp_path / "lake"
    write(pd.concat([frame, extra]), tmp_path / "src" / f"poses_{DAY}.parquet")
    plain = poses_frame(DAY, robots=("r1",), controls=False)  # a second file without odometry at all,
    write(plain.iloc[[10, 11]], tmp_path / "src" / "late" / f"poses_{DAY}.csv")  # r1 at 10, 11 s -> 2 merged
    summary = ingest(tmp_path / "src", lake, config)
    con = open_lake(lake)
    rows_in = 60 + 6 + 2
    poses = con.sql("select count(*) from poses").fetchall()[0][0]
    by_rule = dict(con.sql("select rule, count(*) from quarantine group by rule").fetchall())
    assert by_rule == {"duplicate_exact": 1, "duplicate_merged": 5, "conflicting_duplicate": 2, "not_finite": 1}
    assert poses == 60 - 1  # r3 at 6 s is quarantined (both copies)
    assert poses + sum(by_rule.values()) == rows_in == summary.rows_in
    assert summary.rows_in == summary.rows_kept + summary.rows_duplicate + summary.rows_quarantined
    assert (summary.rows_kept, summary.rows_duplicate, summary.rows_merged, summary.rows_quarantined) == (59, 6, 5, 3)
    assert summary.rows_duplicate == by_rule["duplicate_exact"] + by_rule["duplicate_merged"]
    assert summary.quarantined_by_rule == {"conflicting_duplicate": 2, "not_finite": 1}
    assert (
        "rows: 68 in, 59 kept, 6 duplicates dropped (5 of them merged into the kept row), 3 quarantined"
        in summary.lines()
    )
    assert _key(con, "r1", 10) == [(0.0, 0.0, 0.0, 0.0, 0.0)] and _key(con, "r3", 5) == [(10.0, 2.0, 0.2, 2.0, 0.0)]
    cat = open_catalog(lake)
    try:
        files = cat.execute(
            "select rows_in, rows_kept, rows_duplicate, rows_quarantined from files order by path"
        ).fetchall()
        days = cat.execute("select rows_in, rows_kept, rows_duplicate, rows_quarantined from file_days").fetchall()
        partition = cat.execute("select rows, rows_duplicate, rows_quarantined from partitions").fetchall()
    finally:
        cat.close()
    for rows_in_file, kept, dup, quar in files + days:
        assert rows_in_file == kept + dup + quar
    # the late file's path sorts first, so its copies (no odometry) are kept, filled from the main file's
    assert files == [(2, 2, 0, 0), (66, 57, 6, 3)]
    assert partition == [(59, 6, 3)]
    _, quality = run_query(lake, load_sql("quality_daily"), {})
    assert [(row[1], row[5], row[6]) for row in quality] == [(59, 6, 3)]  # rows, duplicates, quarantined

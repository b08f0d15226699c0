"""``resample_lake`` on tiny lakes: the gap rule, midnight continuity, bad input, idempotence."""

import datetime as dt

import numpy as np
import pandera.errors
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import DAY0, epoch_s

from pincode.core.angles import wrap_angle
from pincode.core.errors import DataError
from pincode.data.config import DatasetConfig
from pincode.data.resample import resample_lake
from pincode.schemas.poses_1hz import SCHEMA, Poses1Hz


def read_1hz(lake, day=DAY0):
    return pq.read_table(lake / "poses_1hz" / f"date={day.isoformat()}" / "part-0.parquet").to_pandas()


def line(t, speed=1.0, heading=0.0, logged=True):
    t = np.asarray(t, dtype=float)
    d = speed * (t - t[0])
    rec = {"t": t, "x": d * np.cos(heading), "y": d * np.sin(heading), "theta": np.full_like(t, heading)}
    if logged:
        rec["v"], rec["omega"] = np.full_like(t, speed), np.zeros_like(t)
    return rec


def test_30s_and_2h_gaps_split_segments_and_are_never_interpolated(raw_lake):
    base = epoch_s(DAY0, 3600)
    t = np.concatenate(
        [base + np.arange(0, 300.0) + 0.4, base + np.arange(330, 700.0) + 0.4, base + np.arange(7900, 8300.0) + 0.4]
    )
    lake = raw_lake({"r1": line(t)})
    summary = resample_lake(lake, DatasetConfig())
    df = read_1hz(lake)
    assert summary.segments == 3 and df["segment_id"].nunique() == 3
    secs = df["ts"].astype("int64").to_numpy() // 1_000_000 - int(base)
    for a, b in [(300, 330), (700, 7900)]:  # no sample strictly inside a gap
        assert not np.any((secs > a) & (secs < b))
    for seg, group in df.groupby("segment_id"):
        s = group["ts"].astype("int64").to_numpy() // 1_000_000
        assert np.array_equal(np.diff(s), np.ones(len(s) - 1)), "a segment is gap-free on the grid"
        assert seg == s[0], "segment_id is the epoch second of the segment's first sample"
    assert len(df) == 299 + 369 + 399


def test_segment_crossing_midnight_is_continuous_with_one_id(raw_lake):
    start = epoch_s(DAY0, 86400 - 600)
    t = start + np.cumsum(np.random.default_rng(4).uniform(0.8, 1.2, 1200))
    a = 0.02 * (t - t[0])
    lake = raw_lake({"r1": {"t": t, "x": 20 * np.cos(a), "y": 20 * np.sin(a), "theta": wrap_angle(a + np.pi / 2)}})
    summary = resample_lake(lake, DatasetConfig())
    assert summary.days_written == 2
    d0, d1 = read_1hz(lake, DAY0), read_1hz(lake, DAY0 + dt.timedelta(days=1))
    assert d0["segment_id"].nunique() == 1 and d1["segment_id"].nunique() == 1
    assert d0["segment_id"].iloc[0] == d1["segment_id"].iloc[0]
    both = np.concatenate([d0[["x", "y"]].to_numpy(), d1[["x", "y"]].to_numpy()])
    secs = np.concatenate([d0["ts"].astype("int64"), d1["ts"].astype("int64")]) // 1_000_000
    assert secs[len(d0)] - secs[len(d0) - 1] == 1 and secs[len(d0)] % 86400 == 0
    truth_a = 0.02 * (secs - t[0])
    truth = np.column_stack([20 * np.cos(truth_a), 20 * np.sin(truth_a)])
    assert np.abs(both - truth).max() < 1e-4  # no seam at midnight
    assert d0["derived_controls"].all()
    assert np.abs(np.concatenate([d0["v"], d1["v"]])[2:-2] - 0.4).max() < 1e-3


def test_bad_input_is_counted_not_fatal(raw_lake):
    base = epoch_s(DAY0, 1000)
    dup = np.concatenate([np.arange(0, 50.0), [49.0, 49.0], np.arange(50, 100.0)]) + base
    lake = raw_lake(
        {
            "dup": line(np.sort(dup)),
            "single": line([base + 5.5]),
            "short": line(base + np.array([0.0, 0.5])),  # two records, no whole second strictly... one sample
        }
    )
    summary = resample_lake(lake, DatasetConfig())
    assert summary.skipped["duplicate_timestamps"] == 2
    assert summary.skipped["single_record_segments"] == 1
    df = read_1hz(lake)
    assert set(df["robot_id"]) == {"dup", "short"}
    assert np.isfinite(df[["x", "y", "theta", "v", "omega"]].to_numpy()).all()
    assert (df[df.robot_id == "dup"]["ts"].diff().dropna() == pd_second()).all()


def pd_second():
    import pandas as pd

    return pd.Timedelta(seconds=1)


def test_logged_controls_are_splined_and_absent_ones_derived(raw_lake):
    base = epoch_s(DAY0, 500)
    lake = raw_lake(
        {
            "logged": line(base + np.arange(0, 100.0) + 0.25, speed=2.0),
            "bare": line(base + np.arange(0, 100.0) + 0.75, speed=2.0, logged=False),
        }
    )
    resample_lake(lake, DatasetConfig())
    df = read_1hz(lake)
    logged, bare = df[df.robot_id == "logged"], df[df.robot_id == "bare"]
    assert not logged["derived_controls"].any() and bare["derived_controls"].all()
    assert np.allclose(logged["v"], 2.0) and np.allclose(bare["v"], 2.0, atol=1e-9)
    assert np.allclose(bare["omega"], 0.0, atol=1e-9)


def test_rerun_is_a_noop_and_a_changed_day_is_recomputed(raw_lake, tmp_path):
    base = epoch_s(DAY0, 500)
    lake = raw_lake({"r1": line(base + np.arange(0, 100.0))})
    first = resample_lake(lake, DatasetConfig())
    part = lake / "poses_1hz" / f"date={DAY0}" / "part-0.parquet"
    mtime = part.stat().st_mtime_ns
    again = resample_lake(lake, DatasetConfig())
    assert (first.days_written, again.days_written, again.days_unchanged) == (1, 0, 1)
    assert part.stat().st_mtime_ns == mtime
    other_gap = resample_lake(lake, DatasetConfig(max_gap_s=3.0))
    assert other_gap.days_written == 1, "a different gap limit recomputes"
    assert not any(p.name.startswith(".tmp-") for p in (lake / "poses_1hz").iterdir())


def test_empty_lake_and_empty_range_are_clear_errors(raw_lake, tmp_path):
    with pytest.raises(DataError, match="no raw poses"):
        resample_lake(tmp_path / "nothing", DatasetConfig())
    lake = raw_lake({"r1": line(epoch_s(DAY0, 500) + np.arange(0, 100.0))})
    with pytest.raises(DataError, match="between 2030-01-01"):
        resample_lake(lake, DatasetConfig(start="2030-01-01"))


def good_1hz():
    return pa.table(
        {
            "robot_id": ["a", "a", "b"],
            "ts": pa.array([0, 1_000_000, 0], pa.timestamp("us", tz="UTC")),
            "x": [0.0, 1.0, 2.0],
            "y": [0.0, 1.0, 2.0],
            "theta": [np.pi, 0.0, -1.0],
            "v": [0.0, 0.0, 0.0],
            "omega": [0.0, 0.0, 0.0],
            "segment_id": pa.array([0, 0, 0], pa.int64()),
            "derived_controls": [False, False, True],
        },
        schema=SCHEMA,
    )


@pytest.mark.parametrize(
    "column, values",
    [
        ("ts", pa.array([0, 1_500_000, 0], pa.timestamp("us", tz="UTC"))),  # not a whole second
        ("x", pa.array([0.0, float("nan"), 1.0])),  # NaN
        ("v", pa.array([0.0, float("inf"), 1.0])),  # inf
        ("theta", pa.array([0.0, 4.0, 1.0])),  # not wrapped
        ("robot_id", pa.array(["b", "a", "a"])),  # not sorted
        ("ts", pa.array([0, 0, 0], pa.timestamp("us", tz="UTC"))),  # duplicate key
    ],
)
def test_poses_1hz_schema_rejects_each_broken_rule(column, values):
    Poses1Hz.validate(good_1hz())
    table = good_1hz()
    bad = table.set_column(table.schema.get_field_index(column), column, values)
    with pytest.raises(pandera.errors.SchemaErrors):
        Poses1Hz.validate(bad, lazy=True)


def test_corrupt_fix_is_dropped_and_a_teleport_splits_the_segment(raw_lake):
    base = epoch_s(DAY0, 2000)
    rec = line(base + np.arange(0, 200.0) + 0.3, speed=1.0)
    rec["x"][50] = 1.0e6  # a corrupt row that got past ingest
    rec["x"][120:] += 60.0  # relocalised 60 m away, for good
    rec["v"][80:90] = np.nan  # ten records without odometry
    lake = raw_lake({"r1": rec})
    summary = resample_lake(lake, DatasetConfig())
    assert summary.skipped["outlier_rows"] == 1 and summary.skipped["jump_splits"] == 1
    df = read_1hz(lake)
    assert df["segment_id"].nunique() == 2
    assert df["x"].abs().max() < 300 and df["v"].abs().max() < 1.5
    first = df[df.segment_id == df.segment_id.min()]
    secs = first["ts"].astype("int64").to_numpy() // 1_000_000 - int(base)
    derived = first["derived_controls"].to_numpy()
    assert derived[(secs > 80) & (secs < 89)].all() and not derived[(secs < 75)].any()


def test_a_killed_run_leaves_no_visible_partition_and_its_staging_is_cleared(raw_lake):
    lake = raw_lake({"r1": line(epoch_s(DAY0, 500) + np.arange(0, 100.0))})
    stale = lake / "poses_1hz" / f".tmp-date={DAY0.isoformat()}.deadbeef"
    stale.mkdir(parents=True)
    (stale / "part-0.parquet").write_bytes(b"half-written")
    from pincode.lake.views import open_lake

    con = open_lake(lake)
    assert con.sql("select count(*) from poses_1hz").fetchall() == [(0,)], "readers skip staging folders"
    con.close()
    resample_lake(lake, DatasetConfig())
    assert not stale.exists()
    assert len(read_1hz(lake)) == 100

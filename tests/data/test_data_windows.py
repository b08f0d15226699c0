"""Window selection and split: counts, the gap rule, top-N order, day split, an independent SQL check."""

import datetime as dt

import numpy as np
import pandas as pd
import pytest
from conftest import DAY0, epoch_s, expected_top2, movers, straight

from pincode.core.errors import ConfigError, DataError
from pincode.data.build import build_dataset
from pincode.data.config import DatasetConfig
from pincode.data.split import split_days
from pincode.lake.duck import connect

W = 240


def index_of(info):
    return pd.read_parquet(info.path / "index.parquet")


def starts(index):
    return index["start_ts"].astype("int64").to_numpy() // 1_000_000


def test_window_count_per_complete_segment_and_no_window_spans_a_gap(raw_lake, tmp_path):
    t0 = epoch_s(DAY0, 7200)
    t = np.concatenate(
        [
            t0 + np.arange(0, 1001.0),  # segment D = 1000 s
            t0 + np.arange(1030, 1270.0),  # 30 s gap, then D = 239 s (< window)
            t0 + np.arange(8470, 9071.0),
        ]
    )  # 2 h gap, then D = 600 s
    lake = raw_lake({"r": straight(t, lambda r: np.full_like(r, 0.7))})
    info = build_dataset(lake, tmp_path / "ds", DatasetConfig(top_n=1, train_fraction=1.0))
    expected = (1000 - W) // 10 + 1 + 0 + (600 - W) // 10 + 1
    assert info.windows == {"train": expected}
    s = starts(index_of(info))
    rel = s - t0
    inside = ((rel >= 0) & (rel + W <= 1000)) | ((rel >= 8470) & (rel + W <= 9070))
    assert inside.all(), "every window lies inside one complete segment"
    assert len(np.unique(index_of(info)["segment_ids"].map(lambda x: x[0]))) == 2


def test_top_n_order_matches_hand_computation(raw_lake, tmp_path):
    t0 = epoch_s(DAY0, 3600)
    lake = raw_lake(movers(t0))
    info = build_dataset(lake, tmp_path / "ds", DatasetConfig(top_n=2, train_fraction=1.0))
    index = index_of(info)
    assert len(index) == (1500 - W) // 10 + 1
    for r, robots, dist in zip(starts(index) - int(t0), index["robot_ids"], index["distance_m"]):
        assert list(robots) == expected_top2(int(r)), f"window at +{r} s"
        if 360 < r < 1000 - W:
            assert dist[0] == pytest.approx(240.0) and dist[1] == pytest.approx(120.0)
    # starts at +1270 .. +1500 s: robots still log there, but no segment lasts the whole window
    assert info.skipped == {
        "crosses_split": 0,
        "ends_outside_range": 0,
        "no_eligible_robot": 24,
        "fewer_than_n_eligible": 0,
    }


def test_fewer_than_n_eligible_are_skipped_and_counted(raw_lake, tmp_path):
    t0 = epoch_s(DAY0, 3600)
    lake = raw_lake(movers(t0))
    info = build_dataset(lake, tmp_path / "ds", DatasetConfig(top_n=4, train_fraction=1.0))
    assert info.windows == {"train": 37}  # d is eligible for r = 0 .. 360
    assert info.skipped["fewer_than_n_eligible"] == 127 - 37
    with pytest.raises(DataError, match="only 4 robot"):
        build_dataset(lake, tmp_path / "ds", DatasetConfig(top_n=5, train_fraction=1.0))


@pytest.fixture
def three_days(raw_lake):
    """Two robots logging 23:50 - 00:10 across both midnights of days 0 -> 1 -> 2 (three days)."""
    t = np.concatenate(
        [epoch_s(DAY0, 86400 - 600) + np.arange(0, 1200.0), epoch_s(DAY0, 2 * 86400 - 600) + np.arange(0, 1200.0)]
    )
    a = straight(t, lambda r: 0.5 + 0.4 * np.sin(r / 30.0))
    b = straight(t + 0.5, lambda r: 0.5 + 0.4 * np.cos(r / 20.0), heading=2.0)
    return raw_lake({"a": a, "b": b})


def test_train_and_val_share_no_day_and_no_second(three_days, tmp_path):
    info = build_dataset(three_days, tmp_path / "ds", DatasetConfig(top_n=2))
    index = index_of(info)
    s = starts(index)
    day = lambda x: x // 86400
    train, val = index["split"] == "train", index["split"] == "val"
    assert train.any() and val.any()
    train_days = set(day(s[train])) | set(day(s[train] + W))
    val_days = set(day(s[val])) | set(day(s[val] + W))
    assert not train_days & val_days
    assert (s[train] + W).max() < s[val].min()
    # train windows may cross the train-train midnight (day 0 -> 1); none cross train -> val, and none
    # comes within edge_pad_s of it on either side (the resampler reads that much of the other day)
    assert ((s[train] // 86400) != ((s[train] + W) // 86400)).any()
    pad, midnight = DatasetConfig().edge_pad_s, int(epoch_s(DAY0 + dt.timedelta(days=2)))
    assert (s[train] + W).max() == midnight - pad - 10 and s[val].min() == midnight + pad
    assert info.skipped["crosses_split"] == W // 10 + 2 * pad // 10
    manifest = info.path / "manifest.json"
    import json

    splits = json.loads(manifest.read_text())["splits"]
    assert splits["train"]["days"] == [DAY0.isoformat(), (DAY0 + dt.timedelta(days=1)).isoformat()]
    assert splits["val"]["days"] == [(DAY0 + dt.timedelta(days=2)).isoformat()]


def test_independent_sql_over_poses_1hz_reproduces_counts_split_and_top_n(three_days, tmp_path):
    config = DatasetConfig(top_n=1)
    info = build_dataset(three_days, tmp_path / "ds", config)
    index = index_of(info)
    con = connect()
    # brute force: every aligned start, each robot's W + 1 samples counted directly, path summed by lag
    brute = con.execute(f"""
        with p as (select robot_id, epoch_us(ts) // 1000000 as t, segment_id, x, y
                   from read_parquet('{three_days}/poses_1hz/date=*/part-*.parquet')),
        s as (select distinct t as start from p where t % 10 = 0),
        w as (select s.start, p.* from s join p on p.t between s.start and s.start + {W}),
        d as (select start, robot_id, count(*) as n, count(distinct segment_id) as segs,
                     sum(step) as dist
              from (select *, coalesce(sqrt((x - lag(x) over o) ^ 2 + (y - lag(y) over o) ^ 2), 0) as step
                    from w window o as (partition by start, robot_id order by t))
              group by all)
        select start, arg_max(robot_id, dist) as top
        from d where n = {W + 1} and segs = 1
        group by start order by start""").df()
    con.close()
    last_train_day = int(epoch_s(DAY0 + dt.timedelta(days=1)) // 86400)
    midnight, pad = (last_train_day + 1) * 86400, config.edge_pad_s
    keep = ~((brute.start + W >= midnight - pad) & (brute.start < midnight + pad))  # the guard band
    brute = brute[keep]
    ours = pd.DataFrame({"start": starts(index), "top": index["robot_ids"].map(lambda r: r[0])})
    assert len(ours) == len(brute)
    assert (ours["start"].to_numpy() == brute["start"].to_numpy()).all()
    assert (ours["top"].to_numpy() == brute["top"].to_numpy()).all()


def test_split_days_rules():
    days = [DAY0 + dt.timedelta(days=i) for i in range(30)]
    s = split_days(days, DatasetConfig())
    assert sum(v == "train" for v in s.values()) == 24 and sum(v == "val" for v in s.values()) == 6
    assert max(d for d, v in s.items() if v == "train") < min(d for d, v in s.items() if v == "val")
    t = split_days(days, DatasetConfig(test_start=days[10].isoformat(), test_end=days[12].isoformat()))
    assert [t[d] for d in days[10:13]] == ["test"] * 3
    assert sum(v == "train" for v in t.values()) == 21
    assert split_days(days[:2], DatasetConfig()) == {days[0]: "train", days[1]: "val"}
    with pytest.raises(DataError, match="at least 2 days"):
        split_days(days[:1], DatasetConfig())
    assert split_days(days[:1], DatasetConfig(train_fraction=1.0)) == {days[0]: "train"}


def test_lake_windows_view_reproduces_the_top_n_choice(three_days, tmp_path):
    from pincode.lake.views import open_lake

    info = build_dataset(three_days, tmp_path / "ds", DatasetConfig(top_n=2))
    index = index_of(info)
    con = open_lake(three_days)
    view = con.sql("""select epoch_us(start_ts) // 1000000 as start, list(robot_id order by rank) as robots
                      from windows where rank <= 2 and n_eligible >= 2 group by start order by start""").df()
    assert con.sql("select count(distinct date) from poses_1hz").fetchall() == [(3,)]
    con.close()
    ours = dict(zip(starts(index), index["robot_ids"].map(list)))
    theirs = dict(zip(view["start"], view["robots"].map(list)))
    assert len(theirs) == len(ours) + info.skipped["crosses_split"]
    assert all(theirs[s] == robots for s, robots in ours.items())


def test_held_out_test_range_gets_its_own_split(three_days, tmp_path):
    last = (DAY0 + dt.timedelta(days=2)).isoformat()
    info = build_dataset(three_days, tmp_path / "ds", DatasetConfig(top_n=2, test_start=last, test_end=last))
    assert set(info.windows) == {"train", "val", "test"}
    assert (info.path / "windows_test.npy").is_file()
    index = index_of(info)
    assert list(dict.fromkeys(index["split"])) == ["train", "val", "test"]
    s = starts(index)
    assert (s[index["split"] == "test"] >= epoch_s(DAY0 + dt.timedelta(days=2))).all()


def test_verify_dataset_reproduces_a_build_and_catches_a_tampered_index(three_days, tmp_path):
    import pyarrow.parquet as pq

    from pincode.data.verify import verify_dataset

    info = build_dataset(three_days, tmp_path / "ds", DatasetConfig(top_n=2))
    result = verify_dataset(three_days, info.path)
    assert result.ok, result
    assert result.windows == info.windows
    index = index_of(info)
    index.loc[3, "robot_ids"] = list(reversed(index.loc[3, "robot_ids"]))
    index = index.drop(index=7)
    pq.write_table(__import__("pyarrow").Table.from_pandas(index, preserve_index=False), info.path / "index.parquet")
    bad = verify_dataset(three_days, info.path)
    assert not bad.ok and bad.top_n_mismatches == 1 and bad.only_in_query == 1


def test_split_days_test_fraction_holds_out_the_last_days():
    days = [DAY0 + dt.timedelta(days=i) for i in range(10)]
    s = split_days(days, DatasetConfig(test_fraction=0.2))
    assert [s[d] for d in days[-2:]] == ["test", "test"]
    assert [s[d] for d in days[:6]] == ["train"] * 6 and [s[d] for d in days[6:8]] == ["val", "val"]
    assert split_days(days[:3], DatasetConfig(test_fraction=0.1)) == {days[0]: "train", days[1]: "val", days[2]: "test"}
    with pytest.raises(DataError, match="at least 3 days"):
        split_days(days[:2], DatasetConfig(test_fraction=0.3))
    with pytest.raises(ConfigError, match="either test_fraction or test_start"):
        DatasetConfig(test_fraction=0.2, test_start=days[0].isoformat(), test_end=days[0].isoformat())


def test_a_test_day_never_reaches_training_or_selection(three_days, tmp_path):
    """Manifest day lists are disjoint, and every train/val window's samples lie outside the test day."""
    import json

    from pincode.data.loader import open_dataset

    info = build_dataset(three_days, tmp_path / "ds", DatasetConfig(top_n=2, test_fraction=0.34))
    manifest = json.loads((info.path / "manifest.json").read_text())
    days = {name: set(meta["days"]) for name, meta in manifest["splits"].items()}
    assert days["test"] == {(DAY0 + dt.timedelta(days=2)).isoformat()}
    assert not (days["test"] & days["train"]) and not (days["test"] & days["val"]) and not (days["train"] & days["val"])
    index = index_of(info)
    s = starts(index)
    test_day0 = epoch_s(DAY0 + dt.timedelta(days=2))
    for name in ("train", "val"):
        assert (s[index["split"] == name] + W < test_day0).all(), f"a {name} window reaches into the test day"
    assert (s[index["split"] == "test"] >= test_day0).all()
    # the series rows of the test split are disjoint from the rows the other splits read
    ds = open_dataset(info.path)
    rows = {
        name: set((np.asarray(ds.offsets(name))[:, :, None] + np.arange(W + 1)).ravel().tolist()) for name in ds.splits
    }
    assert not (rows["test"] & rows["train"]) and not (rows["test"] & rows["val"])

"""``[dataset] history_s``: each window's recent past stored beside it, equal to the lake's 1 Hz rows."""

import numpy as np
import pandas as pd
import pytest
import torch
from conftest import lake_1hz_rows

from pincode.core.errors import DataError
from pincode.data.build import build_dataset
from pincode.data.config import DatasetConfig
from pincode.data.loader import open_dataset

H = 30


@pytest.fixture
def pair(two_day_lake, tmp_path):
    plain = build_dataset(two_day_lake, tmp_path / "ds", DatasetConfig(top_n=2))
    with_history = build_dataset(two_day_lake, tmp_path / "ds", DatasetConfig(top_n=2, history_s=H))
    return plain, with_history


def test_history_keeps_windows_and_stats_and_changes_only_the_id(pair):
    plain, hist = pair
    assert plain.id != hist.id
    assert plain.windows == hist.windows
    a, b = open_dataset(plain.path), open_dataset(hist.path)
    assert (a.history_s, b.history_s) == (0, H)
    assert a.stats.to_dict() == pytest.approx(b.stats.to_dict()), "history rows are left out of the stats"
    for split in ("train", "val"):
        idx = np.arange(a.n_windows(split))
        x, y = a.take(split, idx, 240), b.take(split, idx, 240, history_s=H)
        assert torch.equal(x.poses, y.poses) and torch.equal(x.controls, y.controls)
        assert x.history is None and y.history.shape == (idx.shape[0], 2, H, 5)


def test_history_rows_are_the_lake_rows_before_the_start_or_nan(pair, two_day_lake):
    _, hist = pair
    ds = open_dataset(hist.path)
    index = pd.read_parquet(hist.path / "index.parquet")
    lookup = lake_1hz_rows(two_day_lake)
    seen_nan = seen_full = 0
    for split in ("train", "val"):
        for i in range(ds.n_windows(split)):
            batch = ds.window(split, i, history_s=H)
            row = index.iloc[int(batch.window_id[0])]
            start = int(row["start_ts"].timestamp())
            for slot, (robot, segment) in enumerate(zip(row["robot_ids"], row["segment_ids"])):
                got = batch.history[0, slot].numpy()
                own = lookup.loc[robot]
                for k, t in enumerate(range(start - H, start)):
                    if t in own.index and int(own.loc[t, "segment_id"]) == segment:
                        want = own.loc[t, ["x", "y", "theta", "v", "omega"]].to_numpy(float)
                        assert np.allclose(got[k], want, atol=1e-4), (split, i, slot, k)
                    else:
                        assert np.isnan(got[k]).all(), (split, i, slot, k)
                seen_nan += int(np.isnan(got).any())
                seen_full += int(np.isfinite(got).all())
    assert seen_nan > 0 and seen_full > 0, "the fixture has windows both with and without a full history"


def test_asking_for_more_history_than_stored_names_the_fix(pair):
    plain, hist = pair
    with pytest.raises(DataError, match="history_s = 10"):
        open_dataset(plain.path).take("train", np.arange(2), 60, history_s=10)
    with pytest.raises(DataError, match=f"stores {H} s"):
        next(open_dataset(hist.path).batches("train", 60, 4, history_s=H + 1))


def test_history_calibration_sweep_runs_on_a_dataset_and_a_huge_prior_is_the_fleet_fit(pair):
    from pincode.bench.history_calibration import sweep

    _, hist = pair
    rows = sweep(str(hist.path), split="val", stride=4, histories=(10, H), priors=(1e12, 1.0))
    cases = [(r["case"], r.get("history_s"), r.get("prior_steps")) for r in rows]
    assert cases == [
        ("unicycle", None, None),
        ("fleet calibration", None, None),
        ("online calibration", 10, 1e12),
        ("online calibration", 10, 1.0),
        ("online calibration", H, 1e12),
        ("online calibration", H, 1.0),
    ]
    fleet = rows[1]
    for r in rows[2::2]:  # an overwhelming prior leaves the fleet's calibration
        assert r["ade60_m"] == pytest.approx(fleet["ade60_m"], rel=1e-6)
    assert all(np.isfinite([r["ade5_m"], r["ade60_m"]]).all() for r in rows)

"""``build_dataset`` layout and idempotence; the memory-mapped loader, prefixes, shuffling, resume."""

import json
import pickle

import numpy as np
import pandas as pd
import pytest
import torch
from conftest import DAY0, lake_1hz_rows

from pincode.cli import main
from pincode.core.errors import DataError
from pincode.core.stats import NormStats
from pincode.data.batch import WindowBatch
from pincode.data.build import build_dataset
from pincode.data.config import DatasetConfig
from pincode.data.loader import collate_windows, open_dataset

W = 240


@pytest.fixture
def built(two_day_lake, tmp_path):
    return build_dataset(two_day_lake, tmp_path / "ds", DatasetConfig(top_n=2))


def test_layout_manifest_and_second_build_is_a_noop(built, two_day_lake, tmp_path):
    names = sorted(p.name for p in built.path.iterdir())
    assert names == [
        "calibration.json",
        "causal_series.npy",
        "index.parquet",
        "manifest.json",
        "series.npy",
        "windows_train.npy",
        "windows_val.npy",
    ]
    manifest = json.loads((built.path / "manifest.json").read_text())
    assert manifest["id"] == built.id and built.built
    assert built.windows == {"train": 127, "val": 127}
    # the calibration is fitted after the atomic swap (derived data, refitted if missing): not in "bytes"
    built_files = [p for p in built.path.iterdir() if p.name != "calibration.json"]
    assert manifest["bytes"] == pytest.approx(sum(p.stat().st_size for p in built_files), abs=8)
    series = np.load(built.path / "series.npy", mmap_mode="r")
    assert series.dtype == np.float32 and series.shape[1] == 5
    assert series.shape[0] < 2 * 127 * (W + 1) / 4, "overlapping windows share their samples"
    assert np.isfinite(series).all()
    mtime = (built.path / "manifest.json").stat().st_mtime_ns
    again = build_dataset(two_day_lake, tmp_path / "ds", DatasetConfig(top_n=2))
    assert (again.id, again.built, again.windows) == (built.id, False, built.windows)
    assert (built.path / "manifest.json").stat().st_mtime_ns == mtime
    other = build_dataset(two_day_lake, tmp_path / "ds", DatasetConfig(top_n=3))
    assert other.id != built.id
    assert not [p for p in (tmp_path / "ds").iterdir() if p.name.startswith(".")]


def test_window_tensors_equal_the_1hz_rows_of_the_indexed_robots(built, two_day_lake):
    ds = open_dataset(built.path)
    index = pd.read_parquet(built.path / "index.parquet")
    lookup = lake_1hz_rows(two_day_lake)
    for split in ("train", "val"):
        for i in (0, ds.n_windows(split) // 2, ds.n_windows(split) - 1):
            batch = ds.window(split, i)
            wid = int(batch.window_id[0])
            row = index.iloc[wid]
            assert row["split"] == split
            start = int(row["start_ts"].timestamp())
            for slot, robot in enumerate(row["robot_ids"]):
                want = lookup.loc[robot].loc[start : start + W][["x", "y", "theta", "v", "omega"]].to_numpy()
                got = torch.cat([batch.poses[0, slot], batch.controls[0, slot]], dim=-1).numpy()
                assert got.shape == (W + 1, 5)
                assert np.allclose(got, want, atol=1e-4)


def test_stats_are_train_only_and_round_trip(built):
    ds = open_dataset(built.path)
    assert isinstance(ds.stats, NormStats)
    assert NormStats.from_dict(ds.stats.to_dict()) == ds.stats
    seen = {}
    for batch in ds.batches("train", W, batch_size=64):
        flat = torch.cat([batch.poses, batch.controls], dim=-1).reshape(-1, batch.poses.shape[1], W + 1, 5)
        for b in range(flat.shape[0]):
            for slot in range(flat.shape[1]):
                off = int(ds.offsets("train")[int(batch.window_id[b]), slot])
                for k in range(W + 1):
                    seen[off + k] = flat[b, slot, k].numpy()
    values = np.array(list(seen.values()), dtype=np.float64)
    assert values[:, 0].mean() == pytest.approx(ds.stats.x_mean, abs=1e-3)
    assert values[:, 1].mean() == pytest.approx(ds.stats.y_mean, abs=1e-3)
    pos_std = np.sqrt((values[:, 0].var() + values[:, 1].var()) / 2)
    assert pos_std == pytest.approx(ds.stats.pos_std, rel=1e-4)
    assert values[:, 3].std() == pytest.approx(ds.stats.v_std, rel=1e-4)
    with pytest.raises(DataError, match="keys"):
        NormStats.from_dict({"x_mean": 1.0})


@pytest.mark.parametrize("horizon", [60, 120, 180, 240])
def test_prefixes_of_every_curriculum_horizon(built, horizon):
    ds = open_dataset(built.path)
    full = next(ds.batches("val", W, batch_size=5))
    part = next(ds.batches("val", horizon, batch_size=5))
    assert part.poses.shape == (5, 2, horizon + 1, 3) and part.controls.shape == (5, 2, horizon + 1, 2)
    assert torch.equal(part.poses, full.prefix(horizon).poses)
    assert torch.equal(part.window_id, full.window_id)
    assert part.poses.dtype == torch.float32


def test_shuffle_is_deterministic_and_start_batch_resumes(built):
    ds = open_dataset(built.path)
    ids = lambda it: [b.window_id.tolist() for b in it]
    epoch = ids(ds.batches("train", 60, batch_size=16, shuffle=True, seed=7))
    assert epoch == ids(ds.batches("train", 60, batch_size=16, shuffle=True, seed=7))
    assert epoch != ids(ds.batches("train", 60, batch_size=16, shuffle=True, seed=8))
    assert ids(ds.batches("train", 60, batch_size=16, shuffle=True, seed=7, start_batch=3)) == epoch[3:]
    flat = sorted(i for b in epoch for i in b)
    assert flat == list(range(ds.n_windows("train"))), "an epoch visits every window once"
    assert len(epoch[-1]) == 127 - 16 * 7
    val_ids = [i for b in ds.batches("val", 60, batch_size=50) for i in b.window_id.tolist()]
    assert val_ids == list(range(127, 254))
    with pytest.raises(ValueError, match="horizon_s"):
        next(ds.batches("train", W + 1, batch_size=4))


def test_torch_dataset_and_dataloader_give_window_batches(built):
    ds = open_dataset(built.path)
    tds = ds.torch_dataset("train", 60)
    assert len(tds) == 127
    assert len(pickle.dumps(tds)) < 2000, "a pickled dataset carries its path, not the series"
    loader = torch.utils.data.DataLoader(tds, batch_size=32, shuffle=False, collate_fn=collate_windows)
    batch = next(iter(loader))
    assert isinstance(batch, WindowBatch) and batch.poses.shape == (32, 2, 61, 3)
    assert torch.equal(batch.poses, next(ds.batches("train", 60, batch_size=32)).poses)
    with pytest.raises(IndexError):
        tds[127]


def test_cli_build_prints_summary_and_errors_cleanly(two_day_lake, tmp_path, capsys):
    out = tmp_path / "cli"
    main(
        [
            "dataset",
            "build",
            "--lake",
            str(two_day_lake),
            "--out",
            str(out),
            "--top-n",
            "2",
            "--quiet",
            "--test-fraction",
            "0",
            "--json",
            str(tmp_path / "s.json"),
        ]
    )
    text = capsys.readouterr().out
    assert "windows: train 127, val 127" in text
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["windows"] == {"train": 127, "val": 127} and summary["bytes"] > 0
    with pytest.raises(SystemExit) as exit_info:
        main(
            [
                "dataset",
                "build",
                "--lake",
                str(two_day_lake),
                "--out",
                str(out),
                "--top-n",
                "9",
                "--quiet",
                "--test-fraction",
                "0",
            ]
        )
    assert exit_info.value.code == 1  # a DataError (the lake has fewer robots): exit status 1
    assert "error: top_n = 9" in capsys.readouterr().err
    main(["dataset", "verify", "--lake", str(two_day_lake), "--dataset", str(out / summary["id"])])
    assert "top-N mismatches 0" in capsys.readouterr().out


def test_a_changed_lake_day_gives_a_new_dataset_id(two_day_lake, built, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    part = next((two_day_lake / "poses" / f"date={DAY0.isoformat()}").glob("part-*.parquet"))
    table = pq.read_table(part)
    shifted = table.set_column(table.schema.get_field_index("x"), "x", pa.compute.add(table["x"], pa.scalar(1.5)))
    pq.write_table(shifted, part)
    again = build_dataset(two_day_lake, tmp_path / "ds", DatasetConfig(top_n=2))
    assert again.built and again.id != built.id
    manifest = json.loads((again.path / "manifest.json").read_text())
    assert manifest["resample"]["days_written"] == 2, "the changed day and the day after it are recomputed"
    assert manifest["stats"]["x_mean"] != pytest.approx(open_dataset(built.path).stats.x_mean)

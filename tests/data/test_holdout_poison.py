"""Poisoned test days: no choice made from a dataset reads its test split.

A small simulated fleet goes through the real ingest (poses and plans) twice: once as simulated, once
with every pose and plan waypoint of the test day moved by 100 m. Both lakes are built into datasets
with the same config. The test split's windows differ (so the checks below could fail), while
everything that is chosen or fitted from the dataset must come out the same, bit for bit: the
train and validation windows, the normalisation stats, the odometry calibration (``calibration.json``),
a few steps of training of a tiny model (loss curves, validation metrics and final weights) and the
stage the run selects.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
import torch
from safetensors.torch import load_file

from pincode.data.build import build_dataset
from pincode.data.calibration import CALIBRATION_FILE
from pincode.data.config import DatasetConfig
from pincode.data.loader import open_dataset
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.lake.plans import ingest_plans
from pincode.settings import Settings
from pincode.sim import SimConfig, simulate
from pincode.train.logger import MemoryLogger
from pincode.train.selection import select_stage
from pincode.train.stages import train_autoencoder, train_cde, train_curriculum
from tests.flows.tiny import write_profile

pytestmark = pytest.mark.slow  # two simulated lakes and datasets: about 50 s

SIM = SimConfig(robots=5, days=3, seed=11, workers=1)
CONFIG = DatasetConfig(window_s=60, slide_s=10, top_n=3, history_s=30, test_fraction=0.34, workers=1)
SHIFT = (60.0, 80.0)
"""What the poisoned copy adds to every test-day x, y [m]: 100 m."""


def _shift_file(path, columns=("x", "y")) -> None:
    table = pq.read_table(path)
    for name, d in zip(columns, SHIFT):
        table = table.set_column(table.schema.get_field_index(name), name, pc.add(table[name], pa.scalar(d)))
    pq.write_table(table, path)


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """``(clean, poisoned)`` opened datasets and the test day (the simulator's last)."""
    root = tmp_path_factory.mktemp("poison")
    simulate(SIM, root / "sim")
    test_day = SIM.day(SIM.days - 1).isoformat()
    shutil.copytree(root / "sim", root / "poisoned")
    poses = sorted((root / "poisoned" / "poses").glob(f"*{test_day}*"))
    plans = sorted((root / "poisoned" / "plans").glob(f"*{test_day}*"))
    assert len(poses) == 1 and len(plans) == 1, (poses, plans)
    for path in poses + plans:
        _shift_file(path)
    out = []
    for name in ("sim", "poisoned"):
        lake = root / f"lake-{name}"
        ingest(root / name / "poses", lake, IngestConfig())
        ingest_plans(root / name / "plans", lake)
        out.append(open_dataset(build_dataset(lake, root / f"ds-{name}", CONFIG).path))
    clean, poisoned = out
    for ds in out:  # the split is by day: only the shifted day is test
        assert ds.manifest["splits"]["test"]["days"] == [test_day]
        assert test_day not in ds.manifest["splits"]["train"]["days"] + ds.manifest["splits"]["val"]["days"]
    return clean, poisoned


def _take(ds, split: str):
    return ds.take(split, np.arange(ds.n_windows(split)), CONFIG.window_s, history_s=CONFIG.history_s)


def test_the_test_split_did_change(pair):
    clean, poisoned = pair
    assert clean.id != poisoned.id
    starts, ids = clean.slots("test")
    p_starts, p_ids = poisoned.slots("test")
    assert starts.size > 10
    same = {(int(s), tuple(r)) for s, r in zip(starts, ids)} & {(int(s), tuple(r)) for s, r in zip(p_starts, p_ids)}
    assert len(same) > 0.9 * starts.size  # the same windows, moved
    a, b = _take(clean, "test"), _take(poisoned, "test")
    row = {(int(s), tuple(r)): i for i, (s, r) in enumerate(zip(p_starts, p_ids))}
    pick = [(i, row[(int(s), tuple(r))]) for i, (s, r) in enumerate(zip(starts, ids)) if (int(s), tuple(r)) in row]
    i, j = map(np.asarray, zip(*pick))
    moved = (b.poses[j, ..., :2] - a.poses[i, ..., :2]).double()
    np.testing.assert_allclose(moved[..., 0].median().item(), SHIFT[0], atol=1e-3)
    np.testing.assert_allclose(moved[..., 1].median().item(), SHIFT[1], atol=1e-3)


def test_train_and_val_windows_are_bit_for_bit_the_same(pair):
    clean, poisoned = pair
    for split in ("train", "val"):
        a_starts, a_ids = clean.slots(split)
        b_starts, b_ids = poisoned.slots(split)
        assert np.array_equal(a_starts, b_starts) and np.array_equal(a_ids, b_ids), split
        a, b = _take(clean, split), _take(poisoned, split)
        for name in ("poses", "controls", "history"):
            x, y = getattr(a, name), getattr(b, name)
            assert torch.equal(torch.nan_to_num(x, nan=-1e9), torch.nan_to_num(y, nan=-1e9)), (split, name)


def test_stats_and_calibration_are_the_same(pair):
    clean, poisoned = pair
    assert clean.manifest["stats"] == poisoned.manifest["stats"]
    docs = [json.loads((ds.path / CALIBRATION_FILE).read_text()) for ds in pair]
    for doc, ds in zip(docs, pair):
        assert doc["dataset"] == ds.id and doc["fitted_on"]["split"] == "train"
        del doc["dataset"], doc["fitted_on"]["dataset"], doc["fitted_on"]["seconds"]
    assert docs[0] == docs[1]
    assert docs[0]["robots_fitted"] > 0 and docs[0]["fleet"]["v_scale"] != 1.0  # a real fit, not the identity


def test_training_and_stage_selection_are_the_same(pair, tmp_path):
    settings = Settings.load(str(write_profile(tmp_path / "tiny.toml", steps=3, ae_steps=3)))
    runs = []
    for k, ds in enumerate(pair):
        out, logger = tmp_path / f"run{k}", MemoryLogger()
        stages = [
            train_autoencoder(ds.path, settings.stage, out, logger=logger),
            train_cde(ds.path, settings.stage, out, logger=logger),
        ]
        stages += [s for s in train_curriculum(ds.path, settings.stage, out, logger=logger).stages]
        forecasting = [s.to_dict() for s in stages if s.stage != "ae"]
        chosen = select_stage(forecasting, settings.stage.train.selection_horizon_s, settings.stage.train.select_stage)
        weights = {s.stage: load_file(str(s.artifact / "weights.safetensors")) for s in stages}
        runs.append((logger.metrics, [s.metrics for s in stages], chosen, weights))
    (log_a, met_a, sel_a, w_a), (log_b, met_b, sel_b, w_b) = runs
    losses = lambda log: [(step, {k: v for k, v in m.items() if "loss" in k or "ade" in k}) for step, m in log]  # noqa: E731
    assert losses(log_a) and losses(log_a) == losses(log_b)  # the loss curves, every step
    assert [{k: v for k, v in m.items() if not k.endswith("_s")} for m in met_a] == [
        {k: v for k, v in m.items() if not k.endswith("_s")} for m in met_b
    ]
    assert (sel_a.stage, sel_a.ade_by_stage) == (sel_b.stage, sel_b.ade_by_stage)
    assert w_a.keys() == w_b.keys() and all(
        w_a[s].keys() == w_b[s].keys() and all(torch.equal(w_a[s][k], w_b[s][k]) for k in w_a[s]) for s in w_a
    )

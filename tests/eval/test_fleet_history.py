"""Table III for a model with a history encoder: fine-tuning chunks and the fleet evaluation carry each robot's past."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pincode.baselines.registry import analytic_baseline
from pincode.data.config import DatasetConfig
from pincode.data.loader import open_dataset
from pincode.eval.config import EvalConfig
from pincode.forecast.fleet import evaluate_fleet
from pincode.model.artifact import load_artifact, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from pincode.sim import SimConfig, simulate
from pincode.train.config import Schedule, TrainConfig
from pincode.train.finetune import SpatialChunks, finetune_fleet
from pincode.train.stage_config import StageConfig

HISTORY_S = 30


@pytest.fixture(scope="module")
def fleet_dataset(tmp_path_factory):
    """A real lake of 6 simulated robots over 3 days: 60 s windows of all 6 robots with 30 s of history."""
    from pincode.data.build import build_dataset
    from pincode.lake.config import IngestConfig
    from pincode.lake.ingest import ingest

    root = tmp_path_factory.mktemp("fleet-history")
    simulate(SimConfig(robots=6, days=3, seed=8, workers=1), root / "sim")
    ingest(root / "sim" / "poses", root / "lake", IngestConfig())
    config = DatasetConfig(
        window_s=60, slide_s=30, top_n=6, train_fraction=0.5, test_fraction=0.34, history_s=HISTORY_S
    )
    return build_dataset(root / "lake", root / "ds", config).path


def _model(dataset) -> PINCoDE:
    config = ModelConfig(
        layout="per_robot", n_robots=3, ae_hidden=8, field_hidden=8, field_hidden_layers=1, history_s=HISTORY_S
    )
    return PINCoDE(config, dataset.stats)


def test_spatial_chunks_carry_each_chunk_robots_own_history(fleet_dataset):
    chunks = SpatialChunks(fleet_dataset, 3)
    whole = open_dataset(fleet_dataset)
    batch = chunks.take("train", np.array([0, 1, 2, 3]), 10, HISTORY_S)
    assert batch.history is not None and tuple(batch.history.shape) == (4, 3, HISTORY_S, 5)
    full = whole.take("train", np.array([0, 1]), 10, HISTORY_S)
    for i in range(4):
        members = chunks.members("train", i // chunks.groups)[i % chunks.groups]
        expected = full.history[i // chunks.groups, members]
        assert torch.equal(batch.history[i].nan_to_num(-9.0), expected.nan_to_num(-9.0))
        assert torch.equal(batch.poses[i], full.poses[i // chunks.groups, members])


def test_a_history_model_fine_tunes_on_chunks_and_is_scored_on_the_fleet(fleet_dataset, tmp_path):
    dataset = open_dataset(fleet_dataset)
    init = save_artifact(_model(dataset), tmp_path / "run" / "cde_60" / "model")
    config = StageConfig(
        train=TrainConfig(cde=Schedule(batch_size=4, max_steps=2, epochs=1), eval_every=2, eval_windows=4, threads=1)
    )
    result = finetune_fleet(fleet_dataset, init, config, tmp_path / "ft", horizon_s=10)
    assert result.steps == 2 and "ade_m@10" in result.metrics
    tuned = load_artifact(result.artifact)
    assert tuned.history_s == HISTORY_S

    models = {
        "pincode_per_robot": load_artifact(init),
        "pincode_finetuned": tuned,
        "unicycle": analytic_baseline("unicycle"),
    }
    fleet = evaluate_fleet(models, fleet_dataset, (5, 10), split="test", config=EvalConfig(batch_size=8))
    logged = fleet.logged
    assert logged.robots == 6 and logged.windows > 10
    for name in models:
        assert np.isfinite(logged.models[name].metrics[10].ade_m)

"""Independent trainings side by side (``--train-workers``): how many at once, their threads, and that two
trainings run in two processes give the weights the same trainings give one after the other."""

from __future__ import annotations

import pytest
import torch

from pincode.baselines.artifact import load_baseline
from pincode.baselines.config import BaselineConfig
from pincode.core.errors import ConfigError
from pincode.model.artifact import load_artifact
from pincode.train.ablations import train_ablations
from pincode.train.baselines import BaselineTraining, train_baselines
from pincode.train.config import Schedule, TrainConfig
from pincode.train.side_by_side import threads_each, trainings_at_once
from pincode.train.stage_config import StageConfig
from pincode.train.stages import train_autoencoder
from tests.model.synthetic_history import full_model_config, write_history_dataset

H = 8
MODEL = full_model_config(H, field_hidden=16, field_hidden_layers=2)
TRAIN = TrainConfig(
    horizon_s=10,
    ae_horizon_s=20,
    eval_every=1000,
    eval_windows=4,
    threads=1,
    cde=Schedule(batch_size=4, epochs=1, max_steps=2),
    autoencoder=Schedule(batch_size=4, epochs=1, max_steps=2),
)


@pytest.mark.parametrize(
    ("trainings", "requested", "cores", "expected"),
    [
        (5, 0, 2, 2),  # 2 cores: two at a time
        (1, 0, 16, 1),  # never more than there are trainings
        (0, 0, 2, 1),
        (4, 3, 2, 3),  # the user's count wins, capped by the trainings
        (4, 1, 2, 1),  # one after the other
    ],
)
def test_trainings_at_once_is_one_per_core_or_the_users_count(trainings, requested, cores, expected):
    assert trainings_at_once(trainings, requested, cores) == expected


def test_side_by_side_trainings_share_the_cores_instead_of_oversubscribing():
    assert threads_each(2, 2, cores=2) == 1
    assert threads_each(2, 1, cores=8) == 1
    assert threads_each(2, 8, cores=8) == 4
    assert threads_each(1, 2, cores=2) == 2  # alone: the profile's threads
    with pytest.raises(ConfigError, match="train workers"):
        trainings_at_once(2, -1)


def _same_weights(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


def test_two_baselines_trained_side_by_side_have_the_weights_of_two_trained_in_turn(tmp_path):
    dataset = write_history_dataset(tmp_path / "ds", n_train=8, n_val=4, n_robots=3, window_s=20, history_s=H)
    config = BaselineTraining(MODEL, TRAIN, BaselineConfig(layers=1, tcn_layers=2, param_tolerance=0.2))
    names = ["gru", "tcn_full"]
    serial = list(train_baselines(names, dataset, config, tmp_path / "serial", workers=1))
    parallel = list(train_baselines(names, dataset, config, tmp_path / "parallel", workers=2))
    assert [s["name"] for s in parallel] == names and [s["steps"] for s in parallel] == [2, 2]
    for name in names:
        assert _same_weights(
            load_baseline(tmp_path / "serial" / name / "model"), load_baseline(tmp_path / "parallel" / name / "model")
        ), name
    assert [s["metrics"] for s in serial] == [s["metrics"] for s in parallel]


def test_two_ablations_trained_side_by_side_have_the_weights_of_two_trained_in_turn(tmp_path):
    dataset = write_history_dataset(tmp_path / "ds", n_train=8, n_val=4, n_robots=3, window_s=20, history_s=H)
    config = StageConfig(MODEL, TRAIN)
    names = ("no_history", "no_heading")
    for folder in ("serial", "parallel"):
        train_autoencoder(dataset, config, tmp_path / folder)
    serial = train_ablations(dataset, config, tmp_path / "serial", ablations=names, workers=1)
    parallel = train_ablations(dataset, config, tmp_path / "parallel", ablations=names, workers=2)
    assert list(parallel) == list(names) and all(r.steps == 2 for r in parallel.values())
    for name in names:
        a = load_artifact(tmp_path / "serial" / "ablations" / name / "cde_10" / "model")
        b = load_artifact(tmp_path / "parallel" / "ablations" / name / "cde_10" / "model")
        assert a.name == b.name and _same_weights(a, b), name
    assert {n: r.metrics for n, r in serial.items()} == {n: r.metrics for n, r in parallel.items()}

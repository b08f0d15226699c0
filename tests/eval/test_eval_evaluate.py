"""``evaluate_batches``: the same windows for every model, the ground truth scores zero, the JSON."""

from __future__ import annotations

import json

import pytest
import torch
from eval_fleet import Oracle, synthetic_batches

from pincode.baselines.constant_velocity import ConstantVelocityForecaster
from pincode.baselines.unicycle import UnicycleForecaster
from pincode.core.errors import DataError
from pincode.eval.config import EvalConfig
from pincode.eval.evaluate import check_horizons, evaluate_batches
from pincode.eval.metrics import ade


@pytest.fixture
def batches():
    return synthetic_batches()


def test_ground_truth_scores_zero_and_baselines_rank_as_expected(batches, tmp_path):
    models = {
        "pincode_per_robot": Oracle(batches),
        "unicycle": UnicycleForecaster(),
        "constant_velocity": ConstantVelocityForecaster(),
    }
    res = evaluate_batches(
        models, batches, (5, 10, 30), dataset_id="synthetic", window_s=30, aliases={"pincode": "pincode_per_robot"}
    )
    assert res.windows == 12 and res.robots == 3
    for m in res.models["pincode_per_robot"].metrics.values():
        assert m.ade_m == 0.0 and m.fde_m == 0.0
    uni, cv = res.models["unicycle"].metrics, res.models["constant_velocity"].metrics
    assert 0 < uni[30].ade_m < cv[30].ade_m
    assert uni[5].ade_m < uni[10].ade_m < uni[30].ade_m
    truth = torch.cat([b.poses for b in batches])
    pred = torch.cat([UnicycleForecaster().forecast(b.initial_pose, b.controls, 1.0) for b in batches])
    assert uni[10].ade_m == pytest.approx(ade(pred, truth, 10), rel=1e-5)

    doc = json.loads(res.save_json(tmp_path / "e.json").read_text())
    assert doc["dataset"] == "synthetic" and doc["split"] == "val" and doc["windows"] == 12
    assert doc["horizons_s"] == [5, 10, 30]
    assert set(doc["models"]) == {"pincode", "pincode_per_robot", "unicycle", "constant_velocity"}
    assert doc["models"]["pincode"]["alias_of"] == "pincode_per_robot"
    assert set(doc["models"]["unicycle"]["ade_m"]) == {"5", "10", "30"}
    assert doc["models"]["unicycle"]["fde_m"]["30"] == pytest.approx(uni[30].fde_m)


def test_horizons_longer_than_the_windows_are_refused(batches):
    with pytest.raises(DataError, match="horizon\\(s\\) 60 s are longer than the dataset's 30 s windows"):
        evaluate_batches({"unicycle": UnicycleForecaster()}, batches, (5, 60), dataset_id="d", window_s=30)
    with pytest.raises(DataError, match="longer than the dataset's 30 s"):  # bound read from the batches
        evaluate_batches({"unicycle": UnicycleForecaster()}, batches, (5, 31), dataset_id="d")
    assert check_horizons([60, 5, 10, 5], 60) == (5, 10, 60)


def test_max_windows_and_examples(batches):
    res = evaluate_batches(
        {"unicycle": UnicycleForecaster()}, batches, (5,), dataset_id="d", config=EvalConfig(max_windows=7, examples=2)
    )
    assert res.windows == 7
    assert res.examples.truth.shape == (2, 3, 6, 3) and res.examples.predictions["unicycle"].shape == (2, 3, 6, 3)
    assert len(set(res.examples.window_id.tolist())) == 2


def test_a_model_returning_the_wrong_shape_is_named(batches):
    class Bad:
        def forecast(self, initial_pose, controls, dt_s):
            return torch.zeros(1, 1, 1, 3)

    with pytest.raises(DataError, match="model bad returned poses"):
        evaluate_batches({"bad": Bad()}, batches, (5,), dataset_id="d")

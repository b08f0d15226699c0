"""``pincode evaluate --baselines gru_full --train-missing`` on a tiny dataset with history: the baseline on
PINCoDE's inputs is trained at the profile's budget, sized to PINCoDE's trainable parameters, fed each
window's history and named in the JSON with what it saw."""

from __future__ import annotations

import json

import pytest

from pincode.cli import main
from tests.model.synthetic_history import write_history_dataset

H = 8
PROFILE = f"""
[model]
layout = "per_robot"
n_robots = 3
latent_per_robot = 4
ae_skip = true
ae_hidden = 8
ae_layers = 2
field_hidden = 24
field_hidden_layers = 2
unicycle_prior = true
field_inputs = "latent_controls"
history_s = {H}
history_hidden = 8
history_features = 4
history_correction = true
history_calibration = true

[train]
horizon_s = 10
eval_every = 1000
eval_windows = 4

[train.cde]
epochs = 1
max_steps = 2
batch_size = 4

[evaluate]
split = "val"
stride = 1
batch_size = 8
interval_draws = 0
examples = 0
histogram_horizon_s = 10

[evaluate.learned]
target_params = 0
param_tolerance = 0.1
layers = 1
residual = "unicycle"
"""


def _run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
        raise SystemExit(0)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def test_evaluate_trains_and_scores_gru_full_with_the_windows_history(tmp_path, capsys):
    dataset = write_history_dataset(tmp_path / "ds", n_train=8, n_val=4, n_robots=3, window_s=20, history_s=H)
    profile = tmp_path / "tiny.toml"
    profile.write_text(PROFILE)
    argv = [
        "evaluate",
        "--dataset",
        str(dataset),
        "--baselines",
        "unicycle,gru_full",
        "--baselines-dir",
        str(tmp_path / "baselines"),
        "--train-missing",
        "--horizons",
        "5,10",
        "--json",
        str(tmp_path / "e.json"),
        "--profile",
        str(profile),
        "--quiet",
    ]
    code, _, err = _run(argv, capsys)
    assert code == 0, err
    assert "trained gru_full" in err
    doc = json.loads((tmp_path / "e.json").read_text())
    assert list(doc["models"]) == ["unicycle", "gru_full"]
    entry = doc["models"]["gru_full"]
    assert set(entry["ade_m"]) == {"5", "10"}
    assert entry["info"]["inputs"] == {
        "controls": True,
        "history_s": H,
        "calibration": True,
        "calibrates_controls": True,
        "correction": True,
        "heading": True,
        "idle": False,
        "plan_context": False,
    }
    metrics = json.loads((tmp_path / "baselines" / "gru_full" / "metrics.json").read_text())
    assert metrics["steps"] == 2 and metrics["history_s"] == H
    assert entry["params"] == metrics["params"]
    assert abs(metrics["params"] - metrics["target_params"]) <= 0.1 * metrics["target_params"]
    # the evaluation fed each window's history: its ADE is the forecast's with the history, not without
    from pincode.baselines.artifact import load_baseline
    from pincode.data.loader import open_dataset
    from pincode.train.metrics import ade_by_horizon

    model = load_baseline(tmp_path / "baselines" / "gru_full" / "model")
    ds = open_dataset(dataset)
    with_history = ade_by_horizon(model.forecast, ds.batches("val", 10, 8, history_s=H), [10])[10]
    without = ade_by_horizon(model.forecast, ds.batches("val", 10, 8), [10])[10]
    assert entry["ade_m"]["10"] == pytest.approx(with_history, rel=1e-5)
    assert abs(with_history - without) > 1e-4
    # a second run finds it trained and does not train again
    code, _, err = _run(argv, capsys)
    assert code == 0 and "trained gru_full" not in err, err

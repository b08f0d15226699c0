"""pincode.tracking against a real MLflow store (SQLite backend, local artifacts; no mocks)."""

import json

import pytest

from pincode.errors import ConfigError, PincodeError
from pincode.tracking import CHALLENGER, CHAMPION, PREVIOUS, Tracker, TrackingConfig, flatten


def new_version(tracker, model_folder, ade, dataset="ds1"):
    run_id = tracker.start_run("retrain-test", {"model": {"hidden": 8}, "train": {"epochs": 1}})
    uri = tracker.log_forecaster(run_id, model_folder)
    version = tracker.register(uri, run_id, {"ade_m.60s": ade, "dataset_id": dataset})
    tracker.end_run(run_id)
    return run_id, version


def test_run_logs_config_metrics_dataset_and_evaluation(tracker, tmp_path):
    run_id = tracker.start_run("r1", {"model": {"hidden": 8, "layout": "per_robot"}, "seed": 3})
    tracker.logger(run_id, "ae/").log_metrics({"loss": 1.0}, step=0)
    tracker.logger(run_id, "ae/").log_metrics({"loss": 0.5}, step=1)
    tracker.log_dataset(run_id, "abc123", tmp_path, {"counts": {"train": 4, "val": 2}})
    plot = tmp_path / "ade.png"
    plot.write_bytes(b"png")
    report = {"dataset": "abc123", "split": "val", "windows": 2, "horizons_s": [60],
              "models": {"pincode": {"ade_m": {"60": 0.4}, "fde_m": {"60": 0.9}}, "unicycle": {"ade_m": {"60": float("nan")}}}}
    tracker.log_evaluation(run_id, report, [plot])
    tracker.end_run(run_id)

    run = tracker.client.get_run(run_id)
    assert run.data.params["model.hidden"] == "8" and run.data.params["seed"] == "3"
    assert run.data.tags["dataset_id"] == "abc123" and run.data.tags["git_commit"]
    assert run.data.metrics["pincode.ade_m.60s"] == pytest.approx(0.4)
    assert "unicycle.ade_m.60s" not in run.data.metrics  # NaN is not logged as a metric
    history = tracker.client.get_metric_history(run_id, "ae/loss")
    assert [(m.step, m.value) for m in history] == [(0, 1.0), (1, 0.5)]
    assert run.inputs.dataset_inputs[0].dataset.name == "abc123"
    names = {a.path for a in tracker.client.list_artifacts(run_id, "evaluation")}
    assert names == {"evaluation/evaluation.json", "evaluation/ade.png"}
    assert json.loads(tracker.client.download_artifacts(run_id, "config.json", str(tmp_path)) and (tmp_path / "config.json").read_text())["seed"] == 3
    assert run.info.status == "FINISHED"


def test_register_promote_previous_champion_and_rollback(tracker, model_folder, tmp_path):
    assert tracker.champion() is None or tracker.champion().version  # module may hold earlier versions
    _, v1 = new_version(tracker, model_folder, 0.5)
    assert tracker.aliases()[CHALLENGER] == v1
    assert tracker.promote(v1, "first champion") in (None, tracker.aliases().get(PREVIOUS))
    _, v2 = new_version(tracker, model_folder, 0.4)
    al = tracker.aliases()
    assert al[CHALLENGER] == v2 and al[CHAMPION] == v1
    assert tracker.promote(v2, "better", by="gate") == v1
    al = tracker.aliases()
    assert (al[CHAMPION], al[PREVIOUS]) == (v2, v1)
    info = tracker.version(v2)
    assert info.tags["alias.reason"] == "better" and info.ade(60) == pytest.approx(0.4)
    assert set(info.aliases) == {CHAMPION, CHALLENGER}

    assert tracker.rollback("v2 misbehaves", by="alice") == (v1, v2)
    al = tracker.aliases()
    assert (al[CHAMPION], al[PREVIOUS]) == (v1, v2)
    assert tracker.version(v1).tags["alias.reason"] == "rollback: v2 misbehaves"
    listed = [v.version for v in tracker.versions()]
    assert listed == sorted(listed, key=int, reverse=True) and {v1, v2} <= set(listed)

    folder = tracker.download_forecaster(v1, tmp_path / "dl")
    assert (folder / "config.json").read_text() == '{"layout": "per_robot"}'
    assert (folder / "weights.safetensors").stat().st_size == 16


def test_errors_are_clear(tracker, tmp_path):
    with pytest.raises(PincodeError, match="no version '999'"):
        tracker.promote("999", "nope")
    with pytest.raises(PincodeError, match="not a model folder"):
        tracker.log_forecaster("x", tmp_path)
    fresh = Tracker(TrackingConfig(tracking_uri=tracker.uri, model_name="nothing-here"))
    assert fresh.aliases() == {} and fresh.champion() is None
    with pytest.raises(PincodeError, match="rollback needs"):
        fresh.rollback("why")


def test_missing_tracking_uri_is_a_config_error(monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    with pytest.raises(ConfigError, match="MLFLOW_TRACKING_URI"):
        Tracker(TrackingConfig())


def test_flatten_nests_with_dots():
    assert flatten({"a": {"b": 1, "c": {"d": 2}}, "e": 3}) == {"a.b": 1, "a.c.d": 2, "e": 3}

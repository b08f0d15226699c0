"""The `gate` task on a real SQLite MLflow registry: tags, alias moves, fail-closed champion errors."""

import json

import pytest

from flows.evaluate_register import gate, markdown_report, version_tags
from pincode.forecast.pyfunc import log_forecaster
from pincode.tracking import Tracker, TrackingConfig
from tests.flows.tiny import write_profile

MODEL = "pincode-forecaster-gate-task"


def report(path, ade, uni=1.0, dataset="ds1", name="pincode"):
    doc = {"dataset": dataset, "split": "val", "windows": 4, "horizons_s": [20],
           "models": {name: {"ade_m": {"20": ade}, "fde_m": {"20": ade}}, "unicycle": {"ade_m": {"20": uni}, "fde_m": {"20": uni}}}}
    path.write_text(json.dumps(doc))
    return {"json": str(path), "report_dir": str(path.parent)}


@pytest.fixture
def setup(tmp_path, monkeypatch):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path}/mlflow.db")
    profile = str(write_profile(tmp_path / "p.toml", unicycle_margin=0.0, model_name=MODEL))
    tracker = Tracker(TrackingConfig(model_name=MODEL))
    model = tmp_path / "model"
    model.mkdir()
    (model / "config.json").write_text("{}")

    def version():
        run_id = tracker.start_run("t", {})
        return tracker.register(log_forecaster(tracker, run_id, model), run_id)

    return tracker, profile, version


def test_first_promote_then_champion_error_fails_closed(setup, tmp_path):
    tracker, profile, version = setup
    v1 = version()
    d1 = gate.fn(v1, report(tmp_path / "r1.json", 0.5), None, profile)
    assert d1["verdict"] == "promote" and tracker.aliases()["champion"] == v1
    assert tracker.version(v1).tags["gate.check.unicycle"] == "true"

    v2 = version()
    broken = {"version": v1, "json": None, "dataset_id": None, "error": "DataError: weights do not fit"}
    d2 = gate.fn(v2, report(tmp_path / "r2.json", 0.1), broken, profile)
    assert d2["verdict"] == "reject" and "re-evaluation failed: DataError" in d2["reason"]
    assert tracker.aliases()["champion"] == v1 and tracker.aliases()["challenger"] == v2
    assert tracker.version(v2).tags["gate.verdict"] == "reject"
    assert version_tags(json.loads((tmp_path / "r2.json").read_text()), broken, 20)["champion_error"].startswith("DataError")

    v3 = version()
    champ = report(tmp_path / "c3.json", 0.4, name="champion")
    d3 = gate.fn(v3, report(tmp_path / "r3.json", 0.3), {"version": v1, "json": champ["json"], "dataset_id": "ds1"}, profile)
    assert d3["verdict"] == "promote" and d3["previous_champion"] == v1
    assert tracker.aliases()["champion"] == v3 and tracker.aliases()["previous-champion"] == v1
    md = markdown_report("2026-01", json.loads((tmp_path / "r3.json").read_text()),
                         {"version": v1, "json": champ["json"]}, d3, None)
    assert "| champion v1 | 0.400 |" in md and "**Verdict: promote**" in md


def test_tags_and_report_carry_the_test_split_the_calibrated_unicycles_and_the_intervals():
    doc = {"dataset": "ds1", "split": "test", "split_days": ["2026-01-10", "2026-01-11"], "windows": 4,
           "horizons_s": [60],
           "uncertainty": {"method": "paired block bootstrap", "blocks": "hour", "n_blocks": 48, "draws": 1000,
                           "level": 0.95, "reference": "unicycle"},
           "models": {"pincode": {"ade_m": {"60": 0.8}, "ade_ci_m": {"60": [0.7, 0.9]},
                                  "ratio_to_reference": {"60": 0.8}, "alias_of": "pincode_per_robot"},
                      "pincode_per_robot": {"ade_m": {"60": 0.8}, "ade_ci_m": {"60": [0.7, 0.9]}},
                      "unicycle": {"ade_m": {"60": 1.0}, "ade_ci_m": {"60": [0.85, 1.15]}},
                      "calibrated_unicycle_per_robot": {"ade_m": {"60": 0.9}, "ade_ci_m": {"60": [0.8, 1.0]}}}}
    tags = version_tags(doc, None, 60)
    assert tags["split"] == "test" and tags["split_days"] == "2026-01-10,2026-01-11"
    assert tags["calibrated_unicycle_per_robot_ade_m.60s"] == "0.9"
    assert tags["ade_m_ci.60s"] == "0.7000,0.9000" and tags["ratio_to_unicycle.60s"] == "0.8"
    md = markdown_report("2026-01", doc, None, {"verdict": "promote", "version": "1", "reason": "r", "champion": "1"}, None)
    assert "`test` split (days 2026-01-10, 2026-01-11" in md
    assert "| pincode_per_robot | 0.800 [0.700, 0.900] |" in md and "48 hour blocks" in md

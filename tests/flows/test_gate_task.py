"""The `gate` task on a real SQLite MLflow registry: tags, alias moves, fail-closed champion errors."""

import json

import pytest

from flows.evaluate_register import gate
from pincode.forecast.pyfunc import log_forecaster
from pincode.registry.config import TrackingConfig
from pincode.registry.tracking import Tracker
from pincode.report.evaluation_report import markdown_report, version_tags
from tests.flows.tiny import write_profile

MODEL = "pincode-forecaster-gate-task"


def report(path, ade, uni=1.0, dataset="ds1", name="pincode"):
    doc = {
        "dataset": dataset,
        "split": "val",
        "windows": 4,
        "horizons_s": [20],
        "models": {
            name: {"ade_m": {"20": ade}, "fde_m": {"20": ade}},
            "unicycle": {"ade_m": {"20": uni}, "fde_m": {"20": uni}},
        },
    }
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
    assert version_tags(json.loads((tmp_path / "r2.json").read_text()), broken)["champion_error"].startswith(
        "DataError"
    )

    v3 = version()
    champ = report(tmp_path / "c3.json", 0.4, name="champion")
    d3 = gate.fn(
        v3, report(tmp_path / "r3.json", 0.3), {"version": v1, "json": champ["json"], "dataset_id": "ds1"}, profile
    )
    assert d3["verdict"] == "promote" and d3["previous_champion"] == v1
    assert tracker.aliases()["champion"] == v3 and tracker.aliases()["previous-champion"] == v1
    md = markdown_report(
        "2026-01", json.loads((tmp_path / "r3.json").read_text()), {"version": v1, "json": champ["json"]}, d3, None
    )
    assert "| champion v1 | 0.400 |" in md and "**Verdict: promote**" in md

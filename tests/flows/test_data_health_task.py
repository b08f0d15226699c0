"""The ``data-health`` task on a tiny lake and a real SQLite MLflow run: ``health.json``, ``health.*``
metrics, the table artifact's rows, and a ``[health]`` threshold failing the month with its reason."""

import json
import logging

import pytest

import flows.data_health as module
from flows.data_health import data_health
from pincode.core.errors import DataError
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.registry.config import TrackingConfig
from pincode.registry.tracking import Tracker
from tests.flows.tiny import write_profile
from tests.lake.helpers import poses_frame, write


@pytest.fixture
def setup(tmp_path, monkeypatch):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path}/mlflow.db")
    frame = poses_frame("2026-01-05", robots=("r1", "r2"), seconds=30)
    frame.loc[[2, 3, 4], "v"] = 50.0  # 3 rows quarantined (v_above_limit) of 60
    write(frame, tmp_path / "src" / "poses_2026-01-05.parquet")
    ingest(tmp_path / "src", tmp_path / "data" / "lake", IngestConfig(quarantine_error_fraction=1.0))
    dataset = tmp_path / "data" / "datasets" / "ds1"
    dataset.mkdir(parents=True)  # no previous month: its calibration is never read
    tables = []
    monkeypatch.setattr(module, "get_run_logger", lambda: logging.getLogger("test"))  # no Prefect run here
    monkeypatch.setattr("prefect.artifacts.create_table_artifact", lambda **kw: tables.append(kw))
    profile = write_profile(tmp_path / "p.toml", model_name="pincode-forecaster-health-task")
    return tmp_path, dataset, profile, tables


def _run(tmp_path, dataset, profile, run_id):
    data = tmp_path / "data"
    out_dir = data / "retrains" / f"2026-01-{run_id[:8]}"
    args = (run_id, str(data / "lake"), str(dataset), "2026-01", "2026-01-01", "2026-01-31", str(out_dir))
    return data_health.fn(*args, str(data), str(profile)), out_dir


def test_health_is_written_logged_and_shown_then_a_threshold_fails_the_month(setup):
    tmp_path, dataset, profile, tables = setup
    tracker = Tracker(TrackingConfig(model_name="pincode-forecaster-health-task"))
    run_id = tracker.start_run("t", {})
    doc, out_dir = _run(tmp_path, dataset, profile, run_id)
    assert doc["lake"]["rows_quarantined"] == 3 and doc["failures"] == []
    assert json.loads((out_dir / "health.json").read_text())["dataset_path"] == str(dataset)
    metrics = tracker.client.get_run(run_id).data.metrics
    assert metrics["health.rows_in"] == 60 and metrics["health.quarantined.v_above_limit"] == 3
    assert metrics["health.robots_seen"] == 2 and "health.coverage.r1" in metrics
    (table,) = tables
    assert (
        table["key"] == "data-health"
        and {"figure": "calibration drift", "value": "no previous month"} in table["table"]
    )

    profile.write_text(profile.read_text() + "\n[health]\nmax_quarantined_fraction = 0.01\n")
    failed = tracker.start_run("t2", {})
    with pytest.raises(
        DataError,
        match=r"3 of 60 rows quarantined \(5\.0%; v_above_limit 3\) > \[health\] max_quarantined_fraction = 0\.01",
    ):
        _run(tmp_path, dataset, profile, failed)
    assert tracker.client.get_run(failed).data.metrics["health.rows_quarantined"] == 3  # recorded before failing
    stored = json.loads((tmp_path / "data" / "retrains" / f"2026-01-{failed[:8]}" / "health.json").read_text())
    assert stored["failures"] and "max_quarantined_fraction" in stored["failures"][0]

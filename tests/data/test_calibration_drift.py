"""Calibration drift against the previous month's retrain (``pincode.data.calibration_drift``) and the
month's health document (``pincode.data.health``) on a tiny lake with a known bad row and gap."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from pincode.core.months import month_before
from pincode.data.calibration import CALIBRATION_FILE, FleetCalibration, OdometryCalibration
from pincode.data.calibration_drift import (
    HEALTH_FILE,
    NO_PREVIOUS,
    calibration_drift,
    previous_dataset,
)
from pincode.data.health import health_metrics, health_rows, month_health
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from tests.lake.helpers import poses_frame, write


def _calibration(fleet: tuple[float, float, float], **robots: tuple[float, float, float]) -> FleetCalibration:
    return FleetCalibration(
        fleet=OdometryCalibration(*fleet),
        per_robot={rid: OdometryCalibration(*abc) for rid, abc in robots.items()},
        steps=100,
        robots_fitted=len(robots),
        fitted_on={"dataset": "x"},
    )


def _dataset(root, name, calibration):
    folder = root / "datasets" / name
    folder.mkdir(parents=True)
    (folder / CALIBRATION_FILE).write_text(json.dumps(calibration.to_dict()))
    return folder


def test_each_robot_is_compared_through_its_own_fit_else_the_fleet():
    now = _calibration((1.0, 1.0, 0.0), r1=(1.10, 0.95, 0.02))
    before = _calibration((1.02, 1.0, 0.01), r1=(1.00, 1.00, 0.00), r2=(0.9, 1.0, 0.0))
    drift = calibration_drift(now, before, ["r2", "r1"], "prev")
    (r1, r2) = drift.robots
    assert (r1.robot_id, r1.v_scale, r1.omega_scale, r1.gyro_bias_radps) == pytest.approx(("r1", 0.10, -0.05, 0.02))
    assert (r2.robot_id, r2.v_scale, r2.gyro_bias_radps) == pytest.approx(("r2", 0.1, 0.0))  # fleet now vs own then
    assert drift.largest("v_scale") == pytest.approx(0.1) and drift.previous == "prev" and drift.note is None
    assert calibration_drift(now, None, ["r1"]).note == NO_PREVIOUS


def test_the_previous_months_dataset_is_found_from_its_retrain_folder(tmp_path):
    assert month_before("2026-01") == "2025-12" and month_before("2026-03") == "2026-02"
    retrains, datasets = tmp_path / "retrains", tmp_path / "datasets"
    assert previous_dataset(retrains, datasets, "2026-02") is None
    old = _dataset(tmp_path, "ds_old", _calibration((1, 1, 0)))
    (retrains / "2026-01-aaaaaaaa" / "report").mkdir(parents=True)  # a retrain from before health.json
    (retrains / "2026-01-aaaaaaaa" / "report" / "evaluation.json").write_text(json.dumps({"dataset": "ds_old"}))
    assert previous_dataset(retrains, datasets, "2026-02") == old
    assert previous_dataset(retrains, datasets, "2026-03") is None  # February has no retrain
    new = _dataset(tmp_path, "ds_new", _calibration((1, 1, 0)))
    (retrains / "2026-01-bbbbbbbb").mkdir()
    (retrains / "2026-01-bbbbbbbb" / HEALTH_FILE).write_text(json.dumps({"dataset_path": "elsewhere/ds_new"}))
    assert previous_dataset(retrains, datasets, "2026-02") == new  # the newest retrain; its folder by name


def test_month_health_joins_the_lake_and_the_drift_and_renders_rows_and_metrics(tmp_path):
    bad = poses_frame("2026-02-02", robots=("r1", "r2"), seconds=20)
    bad.loc[3, "x"] = float("nan")  # r1 at 3 s: quarantined (not_finite)
    bad = bad.drop(index=range(25, 32))  # r2 lacks 5..11 s: one 8 s gap (13 records left)
    write(bad, tmp_path / "src" / "poses_2026-02-02.parquet")
    ingest(tmp_path / "src", tmp_path / "lake", IngestConfig(quarantine_error_fraction=1.0))
    current = _dataset(tmp_path, "ds_feb", _calibration((1.0, 1.0, 0.0), r1=(1.05, 1.0, 0.0)))

    args = (tmp_path / "lake", "2026-02-01", "2026-02-28", 5.0, current, tmp_path / "retrains", tmp_path / "datasets")
    first = month_health(*args, "2026-02").to_dict()
    assert first["calibration_drift"]["note"] == NO_PREVIOUS
    assert {"figure": "calibration drift", "value": NO_PREVIOUS} in health_rows(first)

    _dataset(tmp_path, "ds_jan", _calibration((1.0, 1.0, 0.0), r1=(1.0, 1.0, 0.0)))
    (tmp_path / "retrains" / "2026-01-cccccccc").mkdir(parents=True)
    (tmp_path / "retrains" / "2026-01-cccccccc" / HEALTH_FILE).write_text(
        json.dumps({"dataset_path": str(tmp_path / "datasets" / "ds_jan")})
    )
    doc = month_health(*args, "2026-02").to_dict()
    lake = doc["lake"]
    assert (lake["rows_in"], lake["rows_kept"], lake["rows_quarantined"]) == (33, 32, 1)
    assert lake["quarantined_by_rule"] == {"not_finite": 1} and (lake["gaps"], lake["gap_s"]) == (1, 8.0)
    assert lake["robots_seen"] == 2 and doc["calibration_drift"]["max_abs"]["v_scale"] == pytest.approx(0.05)
    metrics = health_metrics(doc)
    assert metrics["rows_quarantined"] == 1 and metrics["quarantined.not_finite"] == 1 and metrics["gaps"] == 1
    assert metrics["coverage.r2"] == pytest.approx(13 / 86_400) and metrics["calibration_drift_max_abs.v_scale"] > 0
    rows = {r["figure"]: r["value"] for r in health_rows(doc)}
    assert rows["rows quarantined"] == "1 (3.03%): not_finite 1" and rows["gaps > 5 s"] == "1 (8 s in all)"
    assert rows["calibration drift (largest change)"].endswith("against ds_jan")
    assert "drift v +0.0500" in rows["robot r1"] and "1 gaps (8 s)" in rows["robot r2"]
    assert pd.Timestamp(lake["start"]) == pd.Timestamp("2026-02-01")

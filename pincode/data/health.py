"""A month's data health for a retrain: the lake's rows, gaps and coverage and the calibration drift.

:func:`month_health` joins :func:`pincode.lake.health.lake_health` (days ``start..end`` of the lake,
gaps over the dataset's ``max_gap_s``) and
:func:`pincode.data.calibration_drift.drift_since_last_month` (this dataset's ``calibration.json``
against the previous month's retrain) into one :class:`MonthHealth`; from its JSON-able document
:func:`health_metrics` gives the MLflow metrics and :func:`health_rows` the rows of the report's
"Data health" table (and of the Prefect table artifact), so a stored ``health.json`` renders alike.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pincode.data.calibration_drift import FIELDS, CalibrationDrift, drift_since_last_month
from pincode.lake.health import LakeHealth, lake_health


@dataclass(frozen=True)
class MonthHealth:
    """The data health of one retrain's month."""

    month: str
    """The month (``YYYY-MM``) or a label of the day range."""
    dataset_path: str
    """The dataset folder built from it (whose ``calibration.json`` the drift reads)."""
    lake: LakeHealth
    """Rows, gaps and coverage of the lake's days."""
    drift: CalibrationDrift
    """The calibration drift against the previous month's retrain."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (what ``health.json`` holds and :func:`health_rows` reads)."""
        return {
            "month": self.month,
            "dataset_path": self.dataset_path,
            "lake": self.lake.to_dict(),
            "calibration_drift": self.drift.to_dict(),
        }


def month_health(
    lake: str | Path,
    start: dt.date | str,
    end: dt.date | str,
    max_gap_s: float,
    dataset_path: str | Path,
    retrains: str | Path,
    datasets: str | Path,
    month: str,
) -> MonthHealth:
    """The health of days ``start..end`` of ``lake`` (gaps over ``max_gap_s``) and the drift of the
    calibration of the dataset at ``dataset_path`` against the retrain of the month before ``month``
    (found under ``retrains``, its dataset under ``datasets``)."""
    lake_doc = lake_health(lake, start, end, max_gap_s)
    robots = [r.robot_id for r in lake_doc.robots]
    drift = drift_since_last_month(dataset_path, retrains, datasets, month, robots)
    return MonthHealth(month, str(dataset_path), lake_doc, drift)


def health_metrics(doc: dict[str, Any]) -> dict[str, float]:
    """Numeric health figures by MLflow metric name (no ``health.`` prefix; a missing figure is left out)."""
    lake = doc["lake"]
    out: dict[str, float] = {
        k: float(lake[k])
        for k in (
            "rows_in",
            "rows_kept",
            "rows_duplicate",
            "rows_quarantined",
            "quarantined_fraction",
            "gaps",
            "gap_s",
            "robots_seen",
            "days",
        )
    }
    if lake.get("min_coverage") is not None:
        out["min_coverage"] = float(lake["min_coverage"])
    for rule, n in lake["quarantined_by_rule"].items():
        out[f"quarantined.{rule}"] = float(n)
    for robot in lake["robots"]:
        out[f"coverage.{robot['robot_id']}"] = float(robot["coverage"])
    for name, value in doc["calibration_drift"]["max_abs"].items():
        if value is not None:
            out[f"calibration_drift_max_abs.{name}"] = float(value)
    return out


def health_rows(doc: dict[str, Any]) -> list[dict[str, str]]:
    """The "Data health" table: one ``{"figure", "value"}`` row per figure, then one per robot."""
    lake, drift = doc["lake"], doc["calibration_drift"]
    rules = ", ".join(f"{rule} {n}" for rule, n in lake["quarantined_by_rule"].items()) or "none"
    rows = [
        ("days", f"{lake['start']}..{lake['end']}: {lake['days']} with poses"),
        ("rows in", str(lake["rows_in"])),
        ("rows kept", str(lake["rows_kept"])),
        ("duplicates dropped", str(lake["rows_duplicate"])),
        ("rows quarantined", f"{lake['rows_quarantined']} ({lake['quarantined_fraction']:.2%}): {rules}"),
        (f"gaps > {lake['max_gap_s']:g} s", f"{lake['gaps']} ({lake['gap_s']:.0f} s in all)"),
        ("robots seen", str(lake["robots_seen"])),
        ("lowest robot coverage", "-" if lake["min_coverage"] is None else f"{lake['min_coverage']:.1%}"),
    ]
    if drift["previous"] is None:
        rows.append(("calibration drift", drift["note"] or "no previous month"))
    else:
        largest = ", ".join(f"{f} {drift['max_abs'][f]:.4f}" for f in FIELDS if drift["max_abs"][f] is not None)
        rows.append(("calibration drift (largest change)", f"{largest} against {Path(drift['previous']).name}"))
    out = [{"figure": k, "value": v} for k, v in rows]
    by_robot = {r["robot_id"]: r for r in drift["robots"]}
    for robot in lake["robots"]:
        rid = robot["robot_id"]
        text = f"coverage {robot['coverage']:.1%}, {robot['gaps']} gaps ({robot['gap_s']:.0f} s), {robot['days']} days"
        if rid in by_robot:
            d = by_robot[rid]
            text += (
                f"; drift v {d['v_scale']:+.4f}, omega {d['omega_scale']:+.4f}, bias {d['gyro_bias_radps']:+.4f} rad/s"
            )
        out.append({"figure": f"robot {rid}", "value": text})
    return out

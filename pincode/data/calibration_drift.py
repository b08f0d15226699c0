"""How each robot's odometry calibration moved since the previous month's retrain.

A dataset's ``calibration.json`` (:mod:`pincode.data.calibration`, fitted on its train days at the
build) is compared robot by robot with the one of the dataset the previous month's retrain used:
the change of ``v_scale``, ``omega_scale`` and ``gyro_bias_radps`` (this month minus last), each
robot read through ``for_robot`` (its own fit, else its fleet's).

The previous retrain is found under the retrains root (``DataPaths.retrains``: one folder
``<YYYY-MM>-<run id[:8]>`` per run, the newest first): its ``health.json`` names the dataset folder;
an older folder without one names the dataset id in ``report/evaluation.json``, found below the
datasets root. None found: "no previous month".
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pincode.core.errors import DataError
from pincode.core.months import month_before
from pincode.data.calibration import CALIBRATION_FILE, FleetCalibration

HEALTH_FILE = "health.json"
"""What a retrain writes into its folder: the data health, with the dataset folder it was built on."""
NO_PREVIOUS = "no previous month"
FIELDS = ("v_scale", "omega_scale", "gyro_bias_radps")


@dataclass(frozen=True)
class RobotDrift:
    """One robot's calibration change (this month minus the previous one)."""

    robot_id: str
    """The robot."""
    v_scale: float
    """Change of the speed scale ``a`` [-]."""
    omega_scale: float
    """Change of the angular-rate scale ``b`` [-]."""
    gyro_bias_radps: float
    """Change of the gyro bias ``c`` [rad/s]."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"robot_id": self.robot_id, **{f: getattr(self, f) for f in FIELDS}}


@dataclass(frozen=True)
class CalibrationDrift:
    """The calibration drift of a month's robots, or why there is none (:data:`NO_PREVIOUS`)."""

    previous: str | None
    """The previous month's dataset folder compared with, None when not found."""
    robots: tuple[RobotDrift, ...] = ()
    """One entry per robot compared."""
    note: str | None = None
    """Why nothing was compared (``"no previous month"``), else None."""

    def largest(self, name: str) -> float | None:
        """The largest absolute change of field ``name`` over the robots (None without robots)."""
        return max((abs(getattr(r, name)) for r in self.robots), default=None)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {
            "previous": self.previous,
            "note": self.note,
            "max_abs": {f: self.largest(f) for f in FIELDS},
            "robots": [r.to_dict() for r in self.robots],
        }


def calibration_drift(
    current: FleetCalibration, previous: FleetCalibration | None, robots: list[str], previous_name: str | None = None
) -> CalibrationDrift:
    """Per robot of ``robots``: ``current.for_robot(r) - previous.for_robot(r)``; without ``previous``, none."""
    if previous is None:
        return CalibrationDrift(None, (), NO_PREVIOUS)
    out = []
    for rid in sorted(robots):
        now, before = current.for_robot(rid).as_tuple(), previous.for_robot(rid).as_tuple()
        out.append(RobotDrift(rid, *(float(a - b) for a, b in zip(now, before))))
    return CalibrationDrift(previous_name, tuple(out))


def read_calibration(dataset_path: str | Path) -> FleetCalibration:
    """The ``calibration.json`` of a dataset folder; DataError if it is missing or unreadable."""
    path = Path(dataset_path) / CALIBRATION_FILE
    try:
        return FleetCalibration.from_dict(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DataError(f"{path}: cannot read the calibration: {exc}") from exc


def previous_dataset(retrains: str | Path, datasets: str | Path, month: str) -> Path | None:
    """The dataset folder (with a ``calibration.json``) of the newest retrain of the month before ``month``."""
    folders = sorted(Path(retrains).glob(f"{month_before(month)}-*"), key=lambda p: p.stat().st_mtime, reverse=True)
    for folder in folders:
        candidate = _dataset_of(folder, Path(datasets))
        if candidate is not None and (candidate / CALIBRATION_FILE).is_file():
            return candidate
    return None


def _dataset_of(retrain: Path, datasets: Path) -> Path | None:
    try:
        health = retrain / HEALTH_FILE
        if health.is_file():
            path = json.loads(health.read_text(encoding="utf-8")).get("dataset_path")
            if not path:
                return None
            return Path(path) if Path(path).is_dir() else datasets / Path(path).name  # relative to another cwd
        evaluation = retrain / "report" / "evaluation.json"
        if evaluation.is_file():
            ds_id = json.loads(evaluation.read_text(encoding="utf-8")).get("dataset")
            return datasets / str(ds_id) if ds_id else None
    except (OSError, ValueError, AttributeError):
        return None
    return None


def drift_since_last_month(
    dataset_path: str | Path, retrains: str | Path, datasets: str | Path, month: str, robots: list[str]
) -> CalibrationDrift:
    """:func:`calibration_drift` of the dataset at ``dataset_path`` against the previous month's retrain."""
    previous = previous_dataset(retrains, datasets, month)
    if previous is None:
        return CalibrationDrift(None, (), NO_PREVIOUS)
    current = read_calibration(dataset_path)
    return calibration_drift(current, read_calibration(previous), robots, str(previous))

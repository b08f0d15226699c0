"""Training data: 1 Hz resampling, windowing, day split, datasets on disk and the torch loader.

Public API (imported lazily, so ``import pincode.data`` loads neither torch nor DuckDB):

- :class:`~pincode.data.config.DatasetConfig` — the ``[dataset]`` profile table;
- :func:`~pincode.data.resample.resample_lake` -> :class:`~pincode.data.resample.ResampleSummary`;
- :func:`~pincode.data.build.build_dataset` -> :class:`~pincode.data.build.DatasetInfo`;
- :func:`~pincode.data.loader.open_dataset` -> :class:`~pincode.data.loader.Dataset`;
- :class:`~pincode.core.stats.NormStats` (computed by :func:`~pincode.data.stats.stats_from_rows`),
  :class:`~pincode.data.batch.WindowBatch`;
- :func:`~pincode.data.calibration.load_or_fit_calibration` -> :class:`~pincode.data.calibration.FleetCalibration`
  (odometry scale and gyro bias, fleet-wide and per robot, fitted on the train days; `calibration.json`).

See ``docs/dataset.md``.
"""

from __future__ import annotations

from pincode.lazy import lazy_exports

_EXPORTS = {
    "DatasetConfig": "pincode.data.config",
    "resample_lake": "pincode.data.resample",
    "ResampleSummary": "pincode.data.resample",
    "build_dataset": "pincode.data.build",
    "DatasetInfo": "pincode.data.build",
    "open_dataset": "pincode.data.loader",
    "Dataset": "pincode.data.loader",
    "collate_windows": "pincode.data.loader",
    "NormStats": "pincode.core.stats",
    "WindowBatch": "pincode.data.batch",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

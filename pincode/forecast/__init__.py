"""Forecasting for the floor (docs/forecast.md): the ``Forecaster`` facade, spatial grouping (10 -> 100
robots), controls from plans, the robots' recent past, forecasts straight from the lake, the served pyfunc.

Public API:

- ``Forecaster`` (``.load(uri)``, ``.predict``, ``.predict_frame``, ``.forecast``), ``prepare_request``,
  ``FloorRequest``, ``forecast_table`` (:mod:`~pincode.forecast.service`);
- ``balanced_groups``, ``Grouping``: spatial groups of a large floor;
- ``PlanKinematics``, ``controls_from_waypoints``: reference controls from a plan;
- ``history_array``, ``require_history``: a robot's logged past as the history encoder reads it;
- ``forecast_from_lake``, ``LakeForecast``: ``pincode forecast --lake --at`` (with a back-test);
- ``ForecasterPyfunc``, ``pyfunc_signature``, ``log_forecaster``, ``forecast_frame``: the MLflow pyfunc.
"""

from __future__ import annotations

from pincode.lazy import lazy_exports

_EXPORTS = {
    "Forecaster": "pincode.forecast.service",
    "prepare_request": "pincode.forecast.service",
    "FloorRequest": "pincode.forecast.service",
    "forecast_table": "pincode.forecast.service",
    "balanced_groups": "pincode.forecast.grouping",
    "Grouping": "pincode.forecast.grouping",
    "PlanKinematics": "pincode.forecast.plans",
    "controls_from_waypoints": "pincode.forecast.plans",
    "history_array": "pincode.forecast.history",
    "require_history": "pincode.forecast.history",
    "forecast_from_lake": "pincode.forecast.from_lake",
    "LakeForecast": "pincode.forecast.from_lake",
    "ForecasterPyfunc": "pincode.forecast.pyfunc",
    "pyfunc_signature": "pincode.forecast.pyfunc",
    "log_forecaster": "pincode.forecast.pyfunc",
    "forecast_frame": "pincode.forecast.pyfunc",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

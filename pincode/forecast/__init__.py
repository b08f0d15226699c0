"""The forecast for the floor: the ``Forecaster`` facade, the live forecast from a lake, the served MLflow
pyfunc and the 100-robot evaluation (docs/forecast.md).

What users import:

- ``Forecaster``: ``Forecaster.load(uri).predict(initial, controls | waypoints, horizon_s)``
- ``forecast_from_lake``: a forecast at a time (or the newest records) of a lake
- ``log_forecaster``: the served model
- ``evaluate_fleet``: the 100-robot floor against the baselines

Everything else is reachable by its module (``pincode.forecast.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "Forecaster": "pincode.forecast.service",
    "forecast_from_lake": "pincode.forecast.from_lake",
    "log_forecaster": "pincode.forecast.pyfunc",
    "evaluate_fleet": "pincode.forecast.fleet",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

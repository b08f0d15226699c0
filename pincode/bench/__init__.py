"""Benchmarks that print figures and record them in docs/benchmarks/history.jsonl (docs/benchmarks.md).

What users import:

- ``run_inference_bench``: the paper-size forecast against plain torchcde
- ``run_training_bench``
- ``run_pipeline_bench``: the month's ingest, resample and dataset
- ``run_forecast_bench``
- ``regenerate``: docs/benchmarks.md from the history

Everything else is reachable by its module (``pincode.bench.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "run_inference_bench": "pincode.bench.inference",
    "run_training_bench": "pincode.bench.training",
    "run_pipeline_bench": "pincode.bench.pipeline",
    "run_forecast_bench": "pincode.bench.forecast",
    "regenerate": "pincode.bench.history_doc",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

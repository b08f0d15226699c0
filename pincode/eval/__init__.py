"""Scoring: metrics, the evaluation of models on a dataset's windows, paired block-bootstrap intervals
(docs/evaluation.md).

What users import:

- ``EvalConfig``: profile ``[evaluate]``
- ``load_models``: PINCoDE's stages and the baselines, by name
- ``evaluate_batches``: models on the same windows
- ``EvalResult``
- ``ade``: average and final displacement errors [m]
- ``fde``
- ``bootstrap``: intervals and paired comparisons
- ``compare``

Everything else is reachable by its module (``pincode.eval.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "EvalConfig": "pincode.eval.config",
    "load_models": "pincode.eval.models",
    "evaluate_batches": "pincode.eval.evaluate",
    "EvalResult": "pincode.eval.evaluate",
    "ade": "pincode.eval.metrics",
    "fde": "pincode.eval.metrics",
    "bootstrap": "pincode.eval.uncertainty",
    "compare": "pincode.eval.uncertainty",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

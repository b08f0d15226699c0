"""Evaluation: metrics (ADE/FDE, heading, moving vs standing), :func:`~pincode.eval.evaluate.evaluate`,
intervals, the report (Markdown tables, PNG figures), the 100-robot fleet and the retrain's evaluation.

Public API:

- ``ade``, ``fde``, ``heading_error``, ``MetricAccumulator``, ``HorizonMetrics`` (:mod:`~pincode.eval.metrics`);
- ``evaluate_batches``, ``EvalResult``, ``dataset_window_s`` (:mod:`~pincode.eval.evaluate`; ``evaluate`` itself
  is imported from that module, whose name it shares);
- ``EvalConfig`` (profile table ``[evaluate]``); ``load_models`` (artifact folders -> named forecasters);
- ``block_labels``, ``bootstrap``, ``compare``, ``BootstrapResult``, ``Interval``: paired block-bootstrap
  intervals over days or hours (:mod:`~pincode.eval.uncertainty`);
- ``write_report``, ``version_tags``, ``markdown_report`` (:mod:`~pincode.eval.report`): the report
  folder, the retrain's registry tags and its Markdown;
- ``render_results``, ``write_results``: ``docs/results.md`` (``pincode evaluate --tables``);
- ``evaluate_fleet``, ``FleetResult``: paper Table III (:mod:`~pincode.eval.fleet`);
- ``evaluate_challenger``, ``evaluate_champion``, ``register_challenger``, ``gate_challenger``: the monthly
  retrain's evaluate-and-register steps (:mod:`~pincode.eval.retrain`).
"""

from __future__ import annotations

from pincode.lazy import lazy_exports

_EXPORTS = {
    "ade": "pincode.eval.metrics",
    "fde": "pincode.eval.metrics",
    "heading_error": "pincode.eval.metrics",
    "MetricAccumulator": "pincode.eval.metrics",
    "HorizonMetrics": "pincode.eval.metrics",
    "evaluate_batches": "pincode.eval.evaluate",
    "EvalResult": "pincode.eval.evaluate",
    "dataset_window_s": "pincode.eval.evaluate",
    "EvalConfig": "pincode.eval.config",
    "load_models": "pincode.eval.models",
    "block_labels": "pincode.eval.uncertainty",
    "bootstrap": "pincode.eval.uncertainty",
    "compare": "pincode.eval.uncertainty",
    "BootstrapResult": "pincode.eval.uncertainty",
    "Interval": "pincode.eval.uncertainty",
    "write_report": "pincode.eval.report",
    "version_tags": "pincode.eval.report",
    "markdown_report": "pincode.eval.report",
    "render_results": "pincode.eval.results_doc",
    "write_results": "pincode.eval.results_doc",
    "evaluate_fleet": "pincode.eval.fleet",
    "FleetResult": "pincode.eval.fleet",
    "evaluate_challenger": "pincode.eval.retrain",
    "evaluate_champion": "pincode.eval.retrain",
    "register_challenger": "pincode.eval.retrain",
    "gate_challenger": "pincode.eval.retrain",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

"""Evaluation: metrics (ADE/FDE, heading, moving vs standing), :func:`pincode.eval.evaluate.evaluate`,
the report (Markdown tables, PNG figures). Public API by module; nothing runs at import.

- :mod:`pincode.eval.metrics`: ``ade``, ``fde``, ``heading_error``, ``MetricAccumulator``, ``HorizonMetrics``
- :mod:`pincode.eval.evaluate`: ``evaluate``, ``evaluate_batches``, ``EvalResult``
- :mod:`pincode.eval.models`: ``load_models`` (artifact folders -> named forecasters)
- :mod:`pincode.eval.report`: ``write_report``; :mod:`pincode.eval.plots`: the figures
- :mod:`pincode.eval.config`: ``EvalConfig`` (profile table ``[evaluate]``)
- :mod:`pincode.eval.uncertainty`: ``block_labels``, ``bootstrap``, ``compare``, ``BootstrapResult``, ``Interval``
  (paired block-bootstrap intervals over days or hours)
- :mod:`pincode.eval.results_doc`: ``render_results``, ``write_results`` (``docs/results.md``, ``pincode evaluate
  --tables``)
"""

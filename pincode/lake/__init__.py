"""The pose-log lake: ingest, validation, quarantine, atomic publishing, catalog and views (docs/lake.md).

Public API:

- :func:`pincode.lake.ingest.ingest` ``(source, lake, config, start=None, end=None, progress=None)
  -> IngestSummary``: pose-log files into the lake (``pincode ingest``; import it from its module: the
  package attribute ``ingest`` is that module).
- :class:`~pincode.lake.config.IngestConfig`: rules and thresholds (profile table ``[ingest]``).
- :func:`~pincode.lake.views.open_lake` ``(lake_root) -> duckdb connection``: in-memory DuckDB with
  every ``sql/views_<name>.sql`` over the lake (``pincode sql``); :func:`~pincode.lake.views.fetch_consistent`
  reruns a read that raced an ingest.
- :func:`~pincode.lake.readonly.lock_read_only` ``(con, lake_root)`` and
  :func:`~pincode.lake.readonly.check_read_statement` ``(con, text)``: what makes ``pincode sql``
  read-only (an engine lock to the lake's files, and SELECT / EXPLAIN-of-SELECT only).
- :func:`~pincode.lake.publish.publish_day`: staging, verification and atomic swap of one day;
  :func:`~pincode.lake.publish_pool.publish_days`: several days at once in worker processes
  (``IngestConfig.workers > 1``), results in day order.

Modules: :mod:`~pincode.lake.catalog` (the ``catalog.duckdb`` tables), :mod:`~pincode.lake.layout` (where
everything lives under a lake root); internals: :mod:`~pincode.lake.sources` (finding and hashing files),
:mod:`~pincode.lake.read` (chunked reading, file rules), :mod:`~pincode.lake.parse` (typing),
:mod:`~pincode.lake.land` (row rules, per-day fragments), :mod:`~pincode.lake.duck` (the one place that
opens DuckDB).
"""

from __future__ import annotations

from pincode.lazy import lazy_exports

_EXPORTS = {
    "IngestSummary": "pincode.lake.ingest",
    "IngestConfig": "pincode.lake.config",
    "open_lake": "pincode.lake.views",
    "fetch_consistent": "pincode.lake.views",
    "lock_read_only": "pincode.lake.readonly",
    "check_read_statement": "pincode.lake.readonly",
    "publish_day": "pincode.lake.publish",
    "DayResult": "pincode.lake.publish",
    "publish_days": "pincode.lake.publish_pool",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

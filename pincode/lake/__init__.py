"""Ingest, validation, quarantine and the DuckDB/Parquet lake (docs/lake.md).

What users import:

- ``IngestConfig``: profile ``[ingest]``
- ``IngestSummary``: what ``pincode.lake.ingest.ingest`` (pose logs and plans into the lake) did
- ``open_lake``: a read-only DuckDB connection with the lake's views (SQL)

Everything else is reachable by its module (``pincode.lake.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "IngestConfig": "pincode.lake.config",
    "IngestSummary": "pincode.lake.ingest",
    "open_lake": "pincode.lake.views",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

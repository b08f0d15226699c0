"""Reports: the evaluation's report folder (Table III, plots) and docs/results.md (docs/evaluation.md).

What users import:

- ``write_report``: an evaluation's report folder
- ``render_results``: one profile's section of docs/results.md
- ``write_results``

Everything else is reachable by its module (``pincode.report.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "write_report": "pincode.report.evaluation_report",
    "render_results": "pincode.report.results_doc",
    "write_results": "pincode.report.results_doc",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

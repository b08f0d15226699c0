"""1 Hz resampling, windows, splits, datasets and the torch loader (docs/dataset.md).

What users import:

- ``DatasetConfig``: profile ``[dataset]``
- ``build_dataset``: a lake's days to a dataset folder
- ``DatasetInfo``
- ``open_dataset``: a dataset folder's windows and series
- ``Dataset``
- ``WindowBatch``: one batch of windows

Everything else is reachable by its module (``pincode.data.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "DatasetConfig": "pincode.data.config",
    "build_dataset": "pincode.data.build",
    "DatasetInfo": "pincode.data.build",
    "open_dataset": "pincode.data.loader",
    "Dataset": "pincode.data.loader",
    "WindowBatch": "pincode.data.batch",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

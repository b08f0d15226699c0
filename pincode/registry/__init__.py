"""The MLflow registry: the client (runs, versions, aliases, the champion) and the ADE gate that promotes
a challenger (docs/operations.md).

What users import:

- ``TrackingConfig``: profile ``[tracking]``
- ``Tracker``: the MLflow client
- ``GateConfig``: profile ``[gates]``
- ``judge``: a challenger's evaluation to the gate's decision

Everything else is reachable by its module (``pincode.registry.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "TrackingConfig": "pincode.registry.config",
    "Tracker": "pincode.registry.tracking",
    "GateConfig": "pincode.registry.gates",
    "judge": "pincode.registry.gates",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

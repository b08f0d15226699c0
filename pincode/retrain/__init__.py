"""The unattended monthly retrain's library side: evaluate the challenger beside the champion, register,
gate; its alerts and wall-clock limits (docs/operations.md). ``flows/`` orchestrates these.

What users import:

- ``evaluate_challenger``: the retrain's steps, one per task
- ``evaluate_champion``
- ``register_challenger``
- ``gate_challenger``
- ``AlertConfig``: profile ``[alerts]``
- ``write_alert``
- ``TimeoutConfig``: profile ``[timeouts]``

Everything else is reachable by its module (``pincode.retrain.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "evaluate_challenger": "pincode.retrain.evaluate_register",
    "evaluate_champion": "pincode.retrain.evaluate_register",
    "register_challenger": "pincode.retrain.evaluate_register",
    "gate_challenger": "pincode.retrain.evaluate_register",
    "AlertConfig": "pincode.retrain.alerts",
    "write_alert": "pincode.retrain.alerts",
    "TimeoutConfig": "pincode.retrain.timeouts",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

"""The baselines: analytic (unicycle, calibrated unicycles, constant velocity, stationary) and learned
(GRU, LSTM, TCN, Transformer, and their ``*_full`` variants on PINCoDE's inputs).

What users import:

- ``BASELINES``: every baseline's name
- ``analytic_baseline``: an analytic baseline by name
- ``build_learned``: a learned baseline's network by name
- ``load_baseline``: a trained learned baseline's folder
- ``BaselineConfig``: profile ``[evaluate.learned]``

Everything else is reachable by its module (``pincode.baselines.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "BASELINES": "pincode.baselines.registry",
    "analytic_baseline": "pincode.baselines.registry",
    "build_learned": "pincode.baselines.registry",
    "load_baseline": "pincode.baselines.artifact",
    "BaselineConfig": "pincode.baselines.config",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

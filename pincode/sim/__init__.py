"""The warehouse fleet simulator, the embedded default source (docs/simulator.md).

What users import:

- ``SimConfig``: profile ``[simulate]``
- ``simulate``: write a fleet's pose logs and plans
- ``true_day``: a day's noise-free truth
- ``build_layout``: the warehouse floor

Everything else is reachable by its module (``pincode.sim.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "SimConfig": "pincode.sim.config",
    "simulate": "pincode.sim.run",
    "true_day": "pincode.sim.run",
    "build_layout": "pincode.sim.layout",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

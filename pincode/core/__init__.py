"""The project's foundation, defined once: channels and units, headings, normalisation stats, the unicycle
integrator, errors, config loading, atomic writes, progress lines, worker pools, fault points.

Every layer may import it; it imports only the standard library, numpy and (the integrator) torch.
What users import:

- ``PincodeError``: user errors; the CLI prints them and exits 2
- ``ConfigError``
- ``DataError``
- ``POSE``: channel names, ``DT_S`` the 1 Hz grid [s]
- ``CONTROL``
- ``SERIES``
- ``DT_S``
- ``wrap_angle``: headings to ``(-pi, pi]``, numpy and torch
- ``NormStats``: the train split's normalisation statistics
- ``integrate_unicycle``: ``(B, R, 3)`` start poses and ``(B, R, T, 2)`` controls to ``(B, R, T, 3)`` poses (RK4)

Everything else is reachable by its module (``pincode.core.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "PincodeError": "pincode.core.errors",
    "ConfigError": "pincode.core.errors",
    "DataError": "pincode.core.errors",
    "POSE": "pincode.core.channels",
    "CONTROL": "pincode.core.channels",
    "SERIES": "pincode.core.channels",
    "DT_S": "pincode.core.channels",
    "wrap_angle": "pincode.core.angles",
    "NormStats": "pincode.core.stats",
    "integrate_unicycle": "pincode.core.unicycle",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

"""The project's vocabulary, defined once: channels and their units, headings, normalisation stats.

Every layer may import it; it imports only numpy and :mod:`pincode.errors` (no torch, no DuckDB).

- :mod:`pincode.core.channels`: ``POSE``, ``CONTROL``, ``SERIES`` channel names, their indices
  ``X, Y, THETA, V, OMEGA``, the 1 Hz grid ``SAMPLE_RATE_HZ``/``DT_S``;
- :func:`pincode.core.angles.wrap_angle`: headings to ``(-pi, pi]`` for numpy and torch alike;
- :class:`pincode.core.stats.NormStats`: the train split's normalisation statistics.
"""

from __future__ import annotations

from pincode.lazy import lazy_exports

_EXPORTS = {
    "wrap_angle": "pincode.core.angles",
    "TWO_PI": "pincode.core.angles",
    "POSE": "pincode.core.channels",
    "CONTROL": "pincode.core.channels",
    "SERIES": "pincode.core.channels",
    "X": "pincode.core.channels",
    "Y": "pincode.core.channels",
    "THETA": "pincode.core.channels",
    "V": "pincode.core.channels",
    "OMEGA": "pincode.core.channels",
    "SAMPLE_RATE_HZ": "pincode.core.channels",
    "DT_S": "pincode.core.channels",
    "NormStats": "pincode.core.stats",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

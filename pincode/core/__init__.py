"""The project's vocabulary, defined once: channels and their units, headings, normalisation stats.

Every layer may import it; it imports only numpy and :mod:`pincode.errors` (no torch, no DuckDB).

- :mod:`pincode.core.channels`: ``POSE``, ``CONTROL``, ``SERIES`` channel names, their indices
  ``X, Y, THETA, V, OMEGA``, the 1 Hz grid ``SAMPLE_RATE_HZ``/``DT_S``;
- :func:`pincode.core.angles.wrap_angle`: headings to ``(-pi, pi]`` for numpy and torch alike;
- :class:`pincode.core.stats.NormStats`: the train split's normalisation statistics.
"""

from pincode.core.angles import wrap_angle
from pincode.core.channels import CONTROL, DT_S, OMEGA, POSE, SAMPLE_RATE_HZ, SERIES, THETA, V, X, Y
from pincode.core.stats import NormStats

__all__ = ["CONTROL", "DT_S", "NormStats", "OMEGA", "POSE", "SAMPLE_RATE_HZ", "SERIES", "THETA", "V", "X", "Y",
           "wrap_angle"]

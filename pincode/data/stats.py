"""Normalisation statistics of a dataset, computed on the train split only."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class NormStats:
    """Means and spreads of the train split's samples (SI units).

    Attributes:
        x_mean: mean x [m].
        y_mean: mean y [m].
        pos_std: pooled standard deviation of x and y about their means [m].
        v_std: standard deviation of v [m/s].
        omega_std: standard deviation of omega [rad/s].
    """

    x_mean: float
    y_mean: float
    pos_std: float
    v_std: float
    omega_std: float

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not np.isfinite(value):
                raise ValueError(f"NormStats.{name} must be finite, got {value}")
        for name in ("pos_std", "v_std", "omega_std"):
            if getattr(self, name) <= 0:
                raise ValueError(f"NormStats.{name} must be > 0, got {getattr(self, name)}")

    def to_dict(self) -> dict[str, float]:
        """``{field: float}``."""
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict[str, float]) -> "NormStats":
        """Inverse of :meth:`to_dict`; unknown or missing keys are an error."""
        expected = set(cls.__dataclass_fields__)
        if set(values) != expected:
            raise ValueError(f"NormStats keys must be {sorted(expected)}, got {sorted(values)}")
        return cls(**{k: float(values[k]) for k in expected})


MIN_STD = 1e-6
"""Floor on a spread (a fleet that never turns must not give omega_std = 0)."""


def stats_from_rows(series: np.ndarray, chunk_rows: int = 1 << 20) -> NormStats:
    """:class:`NormStats` of ``series (rows, 5)`` (x, y, theta, v, omega), read in chunks (memmap-friendly)."""
    n = series.shape[0]
    if n == 0:
        raise ValueError("no train samples to compute normalisation statistics from")
    s1 = np.zeros(5)
    s2 = np.zeros(5)
    for a in range(0, n, chunk_rows):
        block = np.asarray(series[a:a + chunk_rows], dtype=np.float64)
        s1 += block.sum(axis=0)
        s2 += (block * block).sum(axis=0)
    mean = s1 / n
    var = np.maximum(s2 / n - mean * mean, 0.0)
    return NormStats(
        x_mean=float(mean[0]), y_mean=float(mean[1]),
        pos_std=float(max(np.sqrt((var[0] + var[1]) / 2.0), MIN_STD)),
        v_std=float(max(np.sqrt(var[3]), MIN_STD)), omega_std=float(max(np.sqrt(var[4]), MIN_STD)))

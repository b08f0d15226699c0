"""Normalisation statistics of a dataset's train split, as the model stores them.

The dataset exposes ``NormStats`` (``x_mean, y_mean, pos_std, v_std, omega_std``, DESIGN §4);
the model keeps its own frozen copy so that an artifact is self-describing and loading needs no
dataset. :func:`model_stats` accepts any object or mapping with those five fields.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from pincode.errors import DataError

FIELDS = ("x_mean", "y_mean", "pos_std", "v_std", "omega_std")


@dataclass(frozen=True)
class ModelStats:
    """Train-split statistics the model normalises with (SI units)."""

    x_mean: float = 0.0
    """Mean x of the train poses [m]."""
    y_mean: float = 0.0
    """Mean y of the train poses [m]."""
    pos_std: float = 1.0
    """Standard deviation of positions [m] (one value for x and y)."""
    v_std: float = 1.0
    """Standard deviation of the linear velocity [m/s]."""
    omega_std: float = 1.0
    """Standard deviation of the angular velocity [rad/s]."""

    def __post_init__(self) -> None:
        for name in FIELDS:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise DataError(f"normalisation stats: {name} must be a finite number, got {value!r}")
        for name in ("pos_std", "v_std", "omega_std"):
            if getattr(self, name) <= 0:
                raise DataError(f"normalisation stats: {name} must be > 0, got {getattr(self, name)}")

    def to_dict(self) -> dict[str, float]:
        """The stats as a JSON-able dict."""
        return dataclasses.asdict(self)


def model_stats(stats: Any) -> ModelStats:
    """A :class:`ModelStats` from a ``NormStats``, a ``ModelStats`` or a mapping with the five fields."""
    if isinstance(stats, ModelStats):
        return stats
    get = stats.get if isinstance(stats, dict) else (lambda k, d=None: getattr(stats, k, d))
    missing = [name for name in FIELDS if get(name, None) is None]
    if missing:
        raise DataError(f"normalisation stats: missing field(s) {', '.join(missing)}; need {', '.join(FIELDS)}")
    return ModelStats(**{name: float(get(name)) for name in FIELDS})

"""``NormStats``: the normalisation statistics of a dataset's train split, one class for the
dataset that computes them, the model that stores them and the benches that make them up."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Callable, Mapping

from pincode.core.errors import DataError

FIELDS = ("x_mean", "y_mean", "pos_std", "v_std", "omega_std")
"""The five statistics every stats mapping has, in the order of the dataclass and of ``manifest.json``."""

OPTIONAL = ("phi",)
"""Statistics added later: a mapping written before them lacks them and gets the default (0)."""

SPREADS = ("pos_std", "v_std", "omega_std")


@dataclass(frozen=True)
class NormStats:
    """Means, spreads and orientation of the train split's 1 Hz samples (SI units; docs/dataset.md).

    The dataset computes them (:func:`pincode.data.stats.stats_from_rows`), the model keeps a frozen
    copy in its artifact so that loading needs no dataset; the defaults are the identity (no shift,
    unit scales) for models built without data.
    """

    x_mean: float = 0.0
    """Mean x of the train poses [m]."""
    y_mean: float = 0.0
    """Mean y of the train poses [m]."""
    pos_std: float = 1.0
    """Pooled standard deviation of x and y about their means [m] (one value for both)."""
    v_std: float = 1.0
    """Standard deviation of the linear velocity [m/s]."""
    omega_std: float = 1.0
    """Standard deviation of the angular velocity [rad/s]."""
    phi: float = 0.0
    """The site's orientation [rad] in ``(-pi, pi]``: its aisle direction (:mod:`pincode.core.frame`).
    The models read headings as ``theta - phi`` (and site positions rotated by ``-phi`` about the
    mean), so a change of map coordinates changes their inputs not at all. 0 (the map's frame) for
    stats computed before it existed: such a dataset or model reads the map's frame as before."""

    def __post_init__(self) -> None:
        for name in FIELDS + OPTIONAL:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise DataError(f"normalisation stats: {name} must be a finite number, got {value!r}")
        for name in SPREADS:
            if getattr(self, name) <= 0:
                raise DataError(f"normalisation stats: {name} must be > 0, got {getattr(self, name)}")

    def to_dict(self) -> dict[str, float]:
        """``{field: float}``, JSON-able."""
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "NormStats":
        """Inverse of :meth:`to_dict`; an unknown or a missing key is a :class:`DataError` (a key of
        :data:`OPTIONAL` may be missing: stats written before it existed)."""
        if not set(FIELDS) <= set(values) <= set(FIELDS + OPTIONAL):
            raise DataError(
                f"normalisation stats: keys must be {sorted(FIELDS)} (and optionally {sorted(OPTIONAL)}), "
                f"got {sorted(values)}"
            )
        return cls(**{k: float(values[k]) for k in FIELDS + OPTIONAL if k in values})

    @classmethod
    def coerce(cls, stats: Any) -> "NormStats":
        """A :class:`NormStats` from a ``NormStats``, a mapping or any object with the five fields
        (extra keys or attributes are ignored; a missing :data:`OPTIONAL` one gets its default); a
        missing field is a :class:`DataError`."""
        if isinstance(stats, cls):
            return stats
        get: Callable[..., Any] = stats.get if isinstance(stats, Mapping) else (lambda k, d=None: getattr(stats, k, d))
        missing = [name for name in FIELDS if get(name, None) is None]
        if missing:
            raise DataError(f"normalisation stats: missing field(s) {', '.join(missing)}; need {', '.join(FIELDS)}")
        optional = {name: float(get(name)) for name in OPTIONAL if get(name, None) is not None}
        return cls(**{name: float(get(name)) for name in FIELDS}, **optional)

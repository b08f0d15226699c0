"""``HealthConfig``: how damaged a month may be and still be trained on (profile table ``[health]``).

:func:`health_failures` names each threshold a :class:`~pincode.lake.health.LakeHealth` breaks;
:func:`check_health` raises :class:`~pincode.core.errors.DataError` with all of them. The monthly
retrain checks after the dataset build and before any training. The defaults let everything pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pincode.core.config import require
from pincode.core.errors import DataError

if TYPE_CHECKING:  # annotations only: pincode.lake.health opens DuckDB, the config stays light
    from pincode.lake.health import LakeHealth


@dataclass(frozen=True)
class HealthConfig:
    """Thresholds on a month's data health (:mod:`pincode.lake.health`); a month past one is not trained on."""

    max_quarantined_fraction: float = 1.0
    """Largest share of the month's rows in (kept + duplicate + quarantined) that may be quarantined,
    in [0, 1]; 1 never fails."""

    min_robot_coverage: float = 0.0
    """Smallest share of the month's seconds (days with published poses) that every robot seen must
    have a record on, in [0, 1]; 0 never fails."""

    def __post_init__(self) -> None:
        for name in ("max_quarantined_fraction", "min_robot_coverage"):
            value = getattr(self, name)
            require(
                isinstance(value, (int, float))
                and not isinstance(value, bool)
                and math.isfinite(value)
                and 0.0 <= value <= 1.0,
                f"health.{name} must be a fraction in [0, 1], got {value!r}",
            )


def health_failures(health: LakeHealth, config: HealthConfig) -> list[str]:
    """One sentence per threshold of ``config`` that ``health`` breaks (empty: fit to train on)."""
    out = []
    if health.quarantined_fraction > config.max_quarantined_fraction:
        rules = ", ".join(
            f"{rule} {n}" for rule, n in sorted(health.quarantined_by_rule.items(), key=lambda kv: -kv[1])
        )
        out.append(
            f"{health.rows_quarantined} of {health.rows_in} rows quarantined ({health.quarantined_fraction:.1%}; "
            f"{rules}) > [health] max_quarantined_fraction = {config.max_quarantined_fraction:g}"
        )
    low = [r for r in health.robots if r.coverage < config.min_robot_coverage]
    if low:
        worst = ", ".join(f"{r.robot_id} {r.coverage:.1%}" for r in sorted(low, key=lambda r: r.coverage)[:5])
        more = f" and {len(low) - 5} more" if len(low) > 5 else ""
        out.append(
            f"{len(low)} of {len(health.robots)} robots cover less than [health] min_robot_coverage = "
            f"{config.min_robot_coverage:g} of the days' seconds ({worst}{more})"
        )
    return out


def check_health(health: LakeHealth, config: HealthConfig) -> None:
    """Raise :class:`DataError` naming the range and every broken threshold; return if none is."""
    failures = health_failures(health, config)
    if failures:
        raise DataError(f"data health of {health.start}..{health.end}: too damaged to train on: " + "; ".join(failures))

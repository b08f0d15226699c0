"""The lake's data health over a day range: what came in, what was kept, gaps and coverage per robot.

:func:`lake_health` reads the lake's views (``poses``, ``quarantine``; never the catalog, which
belongs to the ingest) through ``sql/health_rows.sql`` and ``sql/health_robots.sql``:

- rows of the range by fate: kept (published poses), dropped duplicates, quarantined by rule, and
  ``rows_in`` their sum (rows without a usable day, whole rejected files, belong to no day range);
- gaps per robot: steps between consecutive records of one robot on one day longer than the
  dataset's ``max_gap_s`` (the resampler does not bridge them), their count and total seconds;
- coverage per robot: the share of the seconds of the range's days (those with published poses)
  on which the robot has a record.

The result is plain data (:meth:`LakeHealth.to_dict`); thresholds live in
:mod:`pincode.lake.health_config`.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pincode.core.sqlfiles import load_sql
from pincode.lake.views import fetch_consistent, open_lake

DAY_S = 86_400


@dataclass(frozen=True)
class RobotHealth:
    """One robot's records over the range."""

    robot_id: str
    """The robot."""
    records: int
    """Published records (rows kept) of the robot in the range."""
    days: int
    """Days of the range on which it has a record."""
    gaps: int
    """Steps longer than ``max_gap_s`` between consecutive records of one day."""
    gap_s: float
    """Total seconds of those steps [s]."""
    coverage: float
    """Share of the range's seconds (days with published poses x 86 400) with a record of the robot, in [0, 1]."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {
            "robot_id": self.robot_id,
            "records": self.records,
            "days": self.days,
            "gaps": self.gaps,
            "gap_s": self.gap_s,
            "coverage": self.coverage,
        }


@dataclass(frozen=True)
class LakeHealth:
    """Rows, gaps and coverage of the days ``start..end`` of a lake."""

    start: dt.date
    """First day of the range."""
    end: dt.date
    """Last day of the range (inclusive)."""
    max_gap_s: float
    """The gap threshold [s] (the dataset's ``max_gap_s``)."""
    days: int
    """Days of the range with published poses (the coverage's denominator, in days)."""
    rows_kept: int
    """Rows published into ``poses``."""
    rows_duplicate: int
    """Copies dropped for a kept copy of their key."""
    quarantined_by_rule: dict[str, int] = field(default_factory=dict)
    """Quarantined rows per rule name."""
    robots: tuple[RobotHealth, ...] = ()
    """One entry per robot with a record in the range, by id."""

    @property
    def rows_quarantined(self) -> int:
        """Rows quarantined, any rule."""
        return sum(self.quarantined_by_rule.values())

    @property
    def rows_in(self) -> int:
        """Rows of the range that came in: kept + duplicate + quarantined."""
        return self.rows_kept + self.rows_duplicate + self.rows_quarantined

    @property
    def quarantined_fraction(self) -> float:
        """Quarantined rows over rows in (0 for an empty range)."""
        return self.rows_quarantined / self.rows_in if self.rows_in else 0.0

    @property
    def gaps(self) -> int:
        """Gaps of every robot."""
        return sum(r.gaps for r in self.robots)

    @property
    def gap_s(self) -> float:
        """Seconds of the gaps of every robot [s]."""
        return float(sum(r.gap_s for r in self.robots))

    @property
    def min_coverage(self) -> float | None:
        """The lowest robot coverage (None without robots)."""
        return min((r.coverage for r in self.robots), default=None)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form, the derived totals included."""
        return {
            "start": self.start.isoformat(),
            "end": self.end.isoformat(),
            "max_gap_s": self.max_gap_s,
            "days": self.days,
            "rows_in": self.rows_in,
            "rows_kept": self.rows_kept,
            "rows_duplicate": self.rows_duplicate,
            "rows_quarantined": self.rows_quarantined,
            "quarantined_fraction": self.quarantined_fraction,
            "quarantined_by_rule": dict(sorted(self.quarantined_by_rule.items())),
            "gaps": self.gaps,
            "gap_s": self.gap_s,
            "robots_seen": len(self.robots),
            "min_coverage": self.min_coverage,
            "robots": [r.to_dict() for r in self.robots],
        }


def lake_health(lake: str | Path, start: dt.date | str, end: dt.date | str, max_gap_s: float = 5.0) -> LakeHealth:
    """Rows in / kept / quarantined by rule, gaps over ``max_gap_s`` and coverage per robot, days ``start..end``.

    Raises :class:`~pincode.core.errors.DataError` if ``lake`` is not a folder.
    """
    first, last = _day(start), _day(end)
    params = {"start": first, "end": last}
    con = open_lake(lake)
    try:
        _, fates = fetch_consistent(con, load_sql("health_rows"), params)
        _, per_robot = fetch_consistent(con, load_sql("health_robots"), {**params, "gap_s": float(max_gap_s)})
    finally:
        con.close()
    kept = duplicate = days = 0
    rules: dict[str, int] = {}
    for action, rule, n, n_days in fates:
        if action == "kept":
            kept, days = int(n), int(n_days)
        elif action == "dropped":
            duplicate += int(n)
        else:
            rules[str(rule)] = rules.get(str(rule), 0) + int(n)
    span_s = days * DAY_S
    robots = tuple(
        RobotHealth(str(rid), int(records), int(n_days), int(gaps), float(gap_s), (seconds / span_s) if span_s else 0.0)
        for rid, records, n_days, gaps, gap_s, seconds in per_robot
    )
    return LakeHealth(first, last, float(max_gap_s), days, kept, duplicate, rules, robots)


def _day(value: dt.date | str) -> dt.date:
    return value if isinstance(value, dt.date) else dt.date.fromisoformat(str(value))

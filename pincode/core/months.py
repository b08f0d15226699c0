"""UTC calendar months named ``YYYY-MM``: parsed once, here, for the CLI, the flows and the library.

A retrain, an ingest and the calibration drift all speak of a month as the string ``"2026-01"``;
:func:`parse_month` is the one parser (strict: four-digit year, two-digit month 01..12) and every
other function here starts from it, so a bad value fails the same way everywhere, naming it.
"""

from __future__ import annotations

import calendar
import datetime as dt
import re

from pincode.core.errors import ConfigError

_MONTH = re.compile(r"(\d{4})-(\d{2})")


def parse_month(month: str, what: str = "month") -> tuple[int, int]:
    """``"YYYY-MM"`` -> ``(year, month)``; ``ConfigError`` naming ``what`` and the bad value otherwise."""
    found = _MONTH.fullmatch(month.strip()) if isinstance(month, str) else None
    if found is None or not 1 <= int(found.group(2)) <= 12:
        raise ConfigError(f"{what}: expected YYYY-MM, got {month!r}")
    return int(found.group(1)), int(found.group(2))


def month_bounds(month: str, what: str = "month") -> tuple[dt.date, dt.date]:
    """The first and the last day of ``month`` (``YYYY-MM``)."""
    year, mon = parse_month(month, what)
    return dt.date(year, mon, 1), dt.date(year, mon, calendar.monthrange(year, mon)[1])


def month_days(month: str, what: str = "month") -> list[str]:
    """Every day of ``month`` as ``YYYY-MM-DD``, in order (28 to 31 of them)."""
    first, last = month_bounds(month, what)
    return [(first + dt.timedelta(days=k)).isoformat() for k in range((last - first).days + 1)]


def month_before(month: str, what: str = "month") -> str:
    """The month before ``month``: ``"2026-01"`` -> ``"2025-12"``."""
    year, mon = parse_month(month, what)
    return f"{year - 1:04d}-12" if mon == 1 else f"{year:04d}-{mon - 1:02d}"


def month_of(when: dt.datetime | dt.date) -> str:
    """``YYYY-MM`` of ``when``; an aware datetime is taken in UTC first (a naive one is taken as UTC)."""
    if isinstance(when, dt.datetime) and when.tzinfo is not None:
        when = when.astimezone(dt.timezone.utc)
    return f"{when.year:04d}-{when.month:02d}"


def previous_month(when: dt.datetime | dt.date) -> str:
    """``YYYY-MM`` of the month before the one ``when`` falls in (UTC): what a retrain started then trains on."""
    return month_before(month_of(when))

"""``pincode.core.months``: the one parser of ``YYYY-MM`` months and what is computed from it."""

from __future__ import annotations

import datetime as dt

import pytest

from pincode.core.errors import ConfigError
from pincode.core.months import month_before, month_bounds, month_days, month_of, parse_month, previous_month


def test_a_month_has_its_calendar_days():
    assert month_bounds("2024-02") == (dt.date(2024, 2, 1), dt.date(2024, 2, 29))  # a leap year
    assert month_bounds("2023-02")[1] == dt.date(2023, 2, 28)
    days = month_days("2026-01")
    assert len(days) == 31 and days[0] == "2026-01-01" and days[-1] == "2026-01-31"
    assert all(
        dt.date.fromisoformat(b) - dt.date.fromisoformat(a) == dt.timedelta(days=1) for a, b in zip(days, days[1:])
    )


def test_the_month_before_crosses_the_year():
    assert month_before("2026-01") == "2025-12" and month_before("2026-03") == "2026-02"
    assert parse_month(" 2026-11 ") == (2026, 11)


def test_the_previous_month_of_an_instant_is_taken_in_utc():
    utc = dt.timezone.utc
    assert previous_month(dt.datetime(2026, 12, 1, 3, 0, tzinfo=utc)) == "2026-11"
    assert previous_month(dt.datetime(2027, 1, 1, 3, 0, tzinfo=utc)) == "2026-12"
    # 00:30 on 1 March at UTC+2 is still 28 February in UTC: the month before is January
    assert previous_month(dt.datetime(2026, 3, 1, 0, 30, tzinfo=dt.timezone(dt.timedelta(hours=2)))) == "2026-01"
    assert month_of(dt.date(2026, 7, 9)) == "2026-07" and previous_month(dt.datetime(2026, 7, 9)) == "2026-06"


@pytest.mark.parametrize(
    "bad", ["2026-13", "2026-00", "2026-1", "26-01", "2026/01", "2026-01-05", "2026-W05", "", "jan"]
)
def test_a_bad_month_is_named(bad):
    for call in (parse_month, month_bounds, month_days, month_before):
        with pytest.raises(ConfigError, match=f"month: expected YYYY-MM, got {bad!r}"):
            call(bad)
    with pytest.raises(ConfigError, match="^--month: expected YYYY-MM"):
        month_bounds(bad, what="--month")

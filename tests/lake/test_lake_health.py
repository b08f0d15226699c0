"""Data health of a hand-checked tiny lake (``pincode.lake.health``) and the ``[health]`` thresholds
that fail a month before training (``pincode.lake.health_config``)."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pandas as pd
import pytest

from pincode.core.errors import ConfigError, DataError
from pincode.lake.config import IngestConfig
from pincode.lake.health import DAY_S, lake_health
from pincode.lake.health_config import HealthConfig, check_health, health_failures
from pincode.lake.ingest import ingest
from pincode.settings import Settings
from tests.lake.helpers import write

DAY3 = pd.Timestamp("2025-01-03", tz="UTC")
DAY4 = pd.Timestamp("2025-01-04", tz="UTC")


def _rows(robot, t0, seconds, x, v=1.0):
    return pd.DataFrame(
        {
            "robot_id": robot,
            "ts": [t0 + pd.Timedelta(seconds=s) for s in seconds],
            "x": x,
            "y": 0.0,
            "theta": 0.0,
            "v": v,
            "omega": 0.0,
        }
    )


@pytest.fixture(scope="module")
def tiny_lake(tmp_path_factory):
    """Day 3: r1 11 good rows at 1 Hz + one inf x (not_finite) + one v of 50 m/s (v_above_limit);
    r2 records at 0, 0 (exact duplicate), 1, 9, 10 and 30 s: gaps of 8 s and 20 s over 5 s.
    Day 4: r1 5 rows at 1 Hz. Day 5 (outside the range asked for): r3."""
    root = tmp_path_factory.mktemp("health")
    r1 = _rows("r1", DAY3, range(13), [float(t) for t in range(11)] + [np.inf, 12.0], [1.0] * 12 + [50.0])
    r2 = _rows("r2", DAY3, [0, 0, 1, 9, 10, 30], 0.0, 0.0)
    write(pd.concat([r1, r2]), root / "src" / "poses_2025-01-03.parquet")
    write(_rows("r1", DAY4, range(5), [0.0, 1, 2, 3, 4]), root / "src" / "poses_2025-01-04.parquet")
    write(_rows("r3", pd.Timestamp("2025-01-05", tz="UTC"), range(3), 0.0), root / "src" / "poses_2025-01-05.parquet")
    ingest(root / "src", root / "lake", IngestConfig(quarantine_error_fraction=1.0))
    return root / "lake"


def test_rows_gaps_robots_and_coverage_of_a_day_range(tiny_lake):
    h = lake_health(tiny_lake, "2025-01-03", dt.date(2025, 1, 4), max_gap_s=5.0)
    assert (h.rows_in, h.rows_kept, h.rows_duplicate, h.rows_quarantined) == (24, 21, 1, 2)
    assert h.quarantined_by_rule == {"not_finite": 1, "v_above_limit": 1}
    assert h.quarantined_fraction == pytest.approx(2 / 24)
    assert h.days == 2  # day 5 is outside the range
    assert [r.robot_id for r in h.robots] == ["r1", "r2"]
    r1, r2 = h.robots
    assert (r1.records, r1.days, r1.gaps, r1.gap_s) == (16, 2, 0, 0.0)
    assert (r2.records, r2.days, r2.gaps, r2.gap_s) == (5, 1, 2, 28.0)
    assert (h.gaps, h.gap_s) == (2, 28.0)
    assert r1.coverage == pytest.approx(16 / (2 * DAY_S)) and r2.coverage == pytest.approx(5 / (2 * DAY_S))
    assert h.min_coverage == r2.coverage
    doc = h.to_dict()
    assert doc["robots_seen"] == 2 and doc["rows_in"] == 24 and doc["robots"][1]["gap_s"] == 28.0


def test_the_gap_threshold_is_the_datasets_max_gap_s(tiny_lake):
    assert lake_health(tiny_lake, "2025-01-03", "2025-01-03", max_gap_s=10.0).gaps == 1  # only the 20 s one
    assert lake_health(tiny_lake, "2025-01-03", "2025-01-03", max_gap_s=30.0).gaps == 0


def test_an_empty_range_is_healthy_by_default_and_has_no_robots(tiny_lake):
    h = lake_health(tiny_lake, "2025-02-01", "2025-02-28")
    assert (h.rows_in, h.days, h.robots, h.min_coverage, h.quarantined_fraction) == (0, 0, (), None, 0.0)
    check_health(h, HealthConfig())


def test_a_month_past_a_threshold_fails_naming_each_reason(tiny_lake):
    h = lake_health(tiny_lake, "2025-01-03", "2025-01-04")
    check_health(h, HealthConfig())  # the defaults pass anything
    with pytest.raises(DataError) as caught:
        check_health(h, HealthConfig(max_quarantined_fraction=0.05, min_robot_coverage=0.5))
    message = str(caught.value)
    assert message.startswith("data health of 2025-01-03..2025-01-04: too damaged to train on: ")
    assert (
        "2 of 24 rows quarantined (8.3%; not_finite 1, v_above_limit 1) > [health] max_quarantined_fraction = 0.05"
        in message
    )
    assert "2 of 2 robots cover less than [health] min_robot_coverage = 0.5" in message and "r2 0.0%" in message
    assert health_failures(h, HealthConfig(max_quarantined_fraction=0.1)) == []


@pytest.mark.parametrize("field", ["max_quarantined_fraction", "min_robot_coverage"])
@pytest.mark.parametrize("value", [-0.1, 1.5, float("nan"), True])
def test_thresholds_are_fractions(field, value):
    with pytest.raises(ConfigError, match=rf"health\.{field} must be a fraction in \[0, 1\]"):
        HealthConfig(**{field: value})


def test_the_profile_section_is_loaded_and_validated(tmp_path):
    assert Settings.load("demo").health == HealthConfig()
    path = tmp_path / "p.toml"
    path.write_text('extends = "demo"\n[health]\nmax_quarantined_fraction = 0.2\nmin_robot_coverage = 0.1\n')
    assert Settings.load(path).health == HealthConfig(0.2, 0.1)
    path.write_text('extends = "demo"\n[health]\nmin_robot_coverage = 2\n')
    with pytest.raises(ConfigError, match=r"\[health\].*min_robot_coverage"):
        Settings.load(path)

"""Data contracts: each schema rule accepts the good frame and rejects the bad one."""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pandas as pd
import pandera.errors
import pyarrow as pa
import pytest

from pincode.lake.land import row_rules
from pincode.schemas.poses import SCHEMA as POSES_SCHEMA
from pincode.schemas.poses import Poses
from pincode.schemas.quarantine import SCHEMA as QUARANTINE_SCHEMA
from pincode.schemas.quarantine import Quarantine
from pincode.schemas.raw_log import raw_log_schema

UTC = dt.timezone.utc


def _raw(n=4):
    return pd.DataFrame(
        {
            "file_row": np.arange(n, dtype=np.int64),
            "robot_id": pd.Series([f"r{i}" for i in range(n)], dtype="str"),
            "ts": pd.Series(pd.date_range("2025-01-03", periods=n, freq="s", tz="UTC")).astype("datetime64[us, UTC]"),
            "x": np.zeros(n),
            "y": np.zeros(n),
            "theta": np.zeros(n),
            "v": np.zeros(n),
            "omega": np.zeros(n),
        }
    )


def _schema(**kw):
    args = dict(
        site_bounds_m=(-10, -10, 10, 10),
        max_abs_v_mps=3.0,
        max_abs_omega_radps=6.0,
        ts_min=dt.datetime(2000, 1, 1, tzinfo=UTC),
        ts_future=dt.datetime(2026, 1, 1, tzinfo=UTC),
        declared=(dt.datetime(2025, 1, 3, tzinfo=UTC), dt.datetime(2025, 1, 4, tzinfo=UTC)),
    )
    args.update(kw)
    return raw_log_schema(**args)


def _rules(frame, schema=None):
    rule = np.full(len(frame), None, dtype=object)
    detail = np.full(len(frame), None, dtype=object)
    row_rules(frame, schema or _schema(), rule, detail)
    return list(rule)


def test_good_raw_frame_passes():
    assert _rules(_raw()) == [None] * 4


@pytest.mark.parametrize(
    "column,value,rule",
    [
        ("x", 11.0, "outside_site_bounds"),
        ("y", -10.5, "outside_site_bounds"),
        ("v", -3.5, "v_above_limit"),
        ("omega", 6.5, "omega_above_limit"),
        ("x", np.inf, "not_finite"),
        ("theta", np.nan, "not_finite"),
        ("robot_id", "", "missing_robot_id"),
        ("ts", pd.Timestamp("1999-12-31", tz="UTC"), "ts_too_early"),
        ("ts", pd.Timestamp("2027-01-01", tz="UTC"), "ts_in_future"),
        ("ts", pd.Timestamp("2025-01-05", tz="UTC"), "ts_outside_declared_range"),
    ],
)
def test_each_row_rule_rejects_its_row(column, value, rule):
    frame = _raw()
    frame.loc[2, column] = value
    assert _rules(frame) == [None, None, rule, None]


def test_highest_priority_rule_wins_and_nullable_controls_pass():
    frame = _raw()
    frame.loc[1, ["v", "omega"]] = np.nan
    frame.loc[3, "ts"] = pd.Timestamp("2027-01-01", tz="UTC")
    frame.loc[3, "x"] = np.inf
    assert _rules(frame) == [None, None, None, "ts_in_future"]


def test_no_bounds_configured_accepts_far_positions():
    frame = _raw()
    frame.loc[0, "x"] = 1e5
    assert _rules(frame, _schema(site_bounds_m=())) == [None] * 4


def _poses(rows):
    robot, ts, x = zip(*rows)
    n = len(rows)
    return pa.table(
        {
            "robot_id": list(robot),
            "ts": pa.array([dt.datetime(2025, 1, 3, 0, 0, s, tzinfo=UTC) for s in ts], pa.timestamp("us", tz="UTC")),
            "x": list(x),
            "y": [0.0] * n,
            "theta": [0.0] * n,
            "v": [None] * n,
            "omega": [0.0] * n,
            "source_file": ["f"] * n,
        },
        schema=POSES_SCHEMA,
    )


def test_poses_sorted_unique_finite():
    Poses.validate(_poses([("a", 0, 0.0), ("a", 1, 0.0), ("b", 0, 0.0)]))
    for bad in (
        [("a", 1, 0.0), ("a", 0, 0.0)],
        [("a", 0, 0.0), ("a", 0, 0.0)],
        [("b", 0, 0.0), ("a", 1, 0.0)],
        [("a", 0, math.inf)],
    ):
        with pytest.raises(pandera.errors.SchemaError):
            Poses.validate(_poses(bad))


def test_poses_theta_half_open():
    table = _poses([("a", 0, 0.0)]).set_column(4, "theta", pa.array([-math.pi]))
    with pytest.raises(pandera.errors.SchemaError):
        Poses.validate(table)


def test_quarantine_file_rules_have_no_row():
    row = {name: [None] for name in QUARANTINE_SCHEMA.names}
    row.update(action=["quarantined"], rule=["file_empty"], source_file=["f"], sha256=["s"], run_id=["r"])
    Quarantine.validate(pa.table(row, schema=QUARANTINE_SCHEMA))
    row.update(file_row=[3])
    with pytest.raises(pandera.errors.SchemaError):
        Quarantine.validate(pa.table(row, schema=QUARANTINE_SCHEMA))
    row.update(rule=["not_finite"], action=["kept"])
    with pytest.raises(pandera.errors.SchemaError):
        Quarantine.validate(pa.table(row, schema=QUARANTINE_SCHEMA))

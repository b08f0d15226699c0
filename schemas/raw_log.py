"""``RawLog``: a chunk of a source pose log after type parsing, before it enters the lake (docs/input-format.md).

The static model states the contract that holds for every source (types, nullability, finite
values); :func:`raw_log_schema` adds the rules that depend on the ingest config and the file
(site bounds, physical limits on ``v`` and ``omega``, the accepted timestamp range). Each check
is named after the quarantine rule it feeds (:data:`ROW_RULES`), so a failure case maps straight to
the rule a row broke.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
import pandas as pd
import pandera.pandas as pa
from pandera.typing.pandas import Series

from pincode.core.channels import POSE, SERIES

#: Row rules in priority order: a row that breaks several is quarantined under the first.
ROW_RULES = (
    "ts_unparseable",
    "ts_too_early",
    "ts_in_future",
    "ts_outside_declared_range",
    "missing_robot_id",
    "not_numeric",
    "not_finite",
    "outside_site_bounds",
    "v_above_limit",
    "omega_above_limit",
)
#: Rules about the timestamp: such rows have no trustworthy day and go to the undated quarantine.
TS_RULES = frozenset(ROW_RULES[:4])


class RawLog(pa.DataFrameModel):
    """One parsed chunk of a pose log: a row per record, in file order."""

    file_row: Series[np.int64] = pa.Field(ge=0, description="0-based row number in the source file")
    robot_id: Series[str] = pa.Field(nullable=False, description="robot identifier (non-empty)")
    ts: Series[pd.DatetimeTZDtype] = pa.Field(
        nullable=False, dtype_kwargs={"unit": "us", "tz": "UTC"}, description="record instant, UTC, microseconds [s]"
    )
    x: Series[np.float64] = pa.Field(nullable=False, description="position east in the site frame [m]")
    y: Series[np.float64] = pa.Field(nullable=False, description="position north in the site frame [m]")
    theta: Series[np.float64] = pa.Field(nullable=False, description="heading, wrapped to (-pi, pi] [rad]")
    v: Series[np.float64] = pa.Field(nullable=True, description="odometry linear velocity [m/s]; null: absent")
    omega: Series[np.float64] = pa.Field(nullable=True, description="odometry angular velocity [rad/s]; null: absent")

    @pa.check("robot_id", name="missing_robot_id")
    def robot_id_not_empty(cls, s: Series[str]) -> Series[bool]:
        return s.str.len() > 0

    @pa.check(*SERIES, name="not_finite")
    def finite(cls, s: Series[float]) -> Series[bool]:
        return pd.Series(np.isfinite(s.to_numpy()), index=s.index)

    class Config:
        strict = True
        coerce = False


def raw_log_schema(
    *,
    site_bounds_m: tuple[float, ...],
    max_abs_v_mps: float,
    max_abs_omega_radps: float,
    ts_min: dt.datetime,
    ts_future: dt.datetime,
    declared: tuple[dt.datetime, dt.datetime] | None,
) -> pa.DataFrameSchema:
    """:class:`RawLog` plus the config- and file-dependent row rules.

    Args:
        site_bounds_m: ``(x_min, y_min, x_max, y_max)`` in metres, or empty for no bounds.
        max_abs_v_mps, max_abs_omega_radps: physical limits on ``|v|`` [m/s] and ``|omega|`` [rad/s].
        ts_min: earliest plausible instant; ``ts_future``: latest (the ingest's start plus slack).
        declared: the file's accepted ``[start, end)`` (declared range widened by the slack), or None.
    """
    schema = RawLog.to_schema()
    extra: dict[str, list[pa.Check]] = {"ts": [], "x": [], "y": [], "v": [], "omega": []}
    extra["ts"].append(pa.Check(lambda s: s >= pd.Timestamp(ts_min), name="ts_too_early"))
    extra["ts"].append(pa.Check(lambda s: s <= pd.Timestamp(ts_future), name="ts_in_future"))
    if declared is not None:
        lo, hi = pd.Timestamp(declared[0]), pd.Timestamp(declared[1])
        extra["ts"].append(pa.Check(lambda s: (s >= lo) & (s < hi), name="ts_outside_declared_range"))
    if site_bounds_m:
        x0, y0, x1, y1 = site_bounds_m
        extra["x"].append(pa.Check(lambda s: (s >= x0) & (s <= x1), name="outside_site_bounds"))
        extra["y"].append(pa.Check(lambda s: (s >= y0) & (s <= y1), name="outside_site_bounds"))
    extra["v"].append(pa.Check(lambda s: s.abs() <= max_abs_v_mps, name="v_above_limit"))
    extra["omega"].append(pa.Check(lambda s: s.abs() <= max_abs_omega_radps, name="omega_above_limit"))
    return schema.update_columns(
        {col: {"checks": schema.columns[col].checks + checks} for col, checks in extra.items() if checks}
    )


#: Rows always validated by pandera besides the suspects (dtypes, strictness and column set are
#: properties of the whole frame, so a sample checks them).
SAMPLE_ROWS = 64


def raw_log_suspects(
    frame: pd.DataFrame,
    *,
    site_bounds_m: tuple[float, ...],
    max_abs_v_mps: float,
    max_abs_omega_radps: float,
    ts_min: dt.datetime,
    ts_future: dt.datetime,
    declared: tuple[dt.datetime, dt.datetime] | None,
) -> np.ndarray:
    """``(n,)`` bool: the rows of ``frame`` that may break a rule of :func:`raw_log_schema` (same arguments).

    A vectorised superset of the schema's failures: a row outside it passes every check, so the
    schema only has to run on the suspects (plus :data:`SAMPLE_ROWS` rows for the frame-level
    checks) to give each failing row exactly the failure cases it gives on the whole frame.
    Comparisons with NaN are False, so ``~(value <= limit)`` also catches NaN and infinities.
    """
    ts_us = frame["ts"].to_numpy(dtype="datetime64[us]", na_value=np.datetime64("NaT"))
    bad = np.isnat(ts_us) | (frame["file_row"].to_numpy() < 0)
    with np.errstate(invalid="ignore"):
        lo = np.datetime64(pd.Timestamp(ts_min).tz_convert("UTC").tz_localize(None), "us")
        hi = np.datetime64(pd.Timestamp(ts_future).tz_convert("UTC").tz_localize(None), "us")
        bad |= ~np.isnat(ts_us) & ((ts_us < lo) | (ts_us > hi))
        if declared is not None:
            d0 = np.datetime64(pd.Timestamp(declared[0]).tz_convert("UTC").tz_localize(None), "us")
            d1 = np.datetime64(pd.Timestamp(declared[1]).tz_convert("UTC").tz_localize(None), "us")
            bad |= ~np.isnat(ts_us) & ((ts_us < d0) | (ts_us >= d1))
        rid = frame["robot_id"]
        bad |= (rid.isna() | (rid.str.len() == 0)).to_numpy(dtype=bool, na_value=True)
        x, y, theta = (frame[c].to_numpy(dtype=np.float64) for c in POSE)
        bad |= ~np.isfinite(x) | ~np.isfinite(y) | ~np.isfinite(theta)
        if site_bounds_m:
            x0, y0, x1, y1 = site_bounds_m
            bad |= ~((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))
        v, omega = (frame[c].to_numpy(dtype=np.float64) for c in ("v", "omega"))
        bad |= ~np.isnan(v) & ~(np.abs(v) <= max_abs_v_mps)
        bad |= ~np.isnan(omega) & ~(np.abs(omega) <= max_abs_omega_radps)
    return bad

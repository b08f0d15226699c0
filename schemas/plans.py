"""``Plans``: plan waypoints of a source (optional table; what was planned, and when it was known).

One row per waypoint: where a plan part brings a robot to rest (a turn, a queue slot, a station, a
bay), when it is planned to arrive there, and when the plan part holding it was issued. The
``issued_ts`` column is what makes "the plans known at t0" a query (``issued_ts <= t0``); a plan
table without it cannot feed a deployable forecast and is refused whole. Each check is named after
the quarantine rule it feeds (:data:`PLAN_ROW_RULES`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pandera.pandas as pa
from pandera.typing.pandas import Series

#: Row rules in priority order: a row that breaks several is quarantined under the first.
PLAN_ROW_RULES = (
    "ts_unparseable",
    "missing_robot_id",
    "not_finite",
    "issued_after_planned",
)
#: Columns a plan file must have (``task_id``, ``waypoint``, ``kind`` are optional and kept when present).
PLAN_REQUIRED = ("robot_id", "x", "y", "theta", "planned_ts", "issued_ts")


class Plans(pa.DataFrameModel):
    """Parsed plan waypoints, one row per waypoint, in file order."""

    file_row: Series[np.int64] = pa.Field(ge=0, description="0-based row number in the source file")
    robot_id: Series[str] = pa.Field(nullable=False, description="robot identifier (non-empty)")
    x: Series[np.float64] = pa.Field(nullable=False, description="waypoint position east in the site frame [m]")
    y: Series[np.float64] = pa.Field(nullable=False, description="waypoint position north in the site frame [m]")
    theta: Series[np.float64] = pa.Field(nullable=False, description="heading on arrival [rad], any range")
    planned_ts: Series[pd.DatetimeTZDtype] = pa.Field(
        nullable=False, dtype_kwargs={"unit": "us", "tz": "UTC"}, description="planned arrival, UTC [s]"
    )
    issued_ts: Series[pd.DatetimeTZDtype] = pa.Field(
        nullable=False,
        dtype_kwargs={"unit": "us", "tz": "UTC"},
        description="instant the plan part holding the waypoint was issued, UTC [s]",
    )

    @pa.check("robot_id", name="missing_robot_id")
    def robot_id_not_empty(cls, s: Series[str]) -> Series[bool]:
        return s.str.len() > 0

    @pa.check("x", "y", "theta", name="not_finite")
    def finite(cls, s: Series[float]) -> Series[bool]:
        return pd.Series(np.isfinite(s.to_numpy()), index=s.index)

    @pa.dataframe_check(name="issued_after_planned")
    def issued_not_after_planned(cls, df: pd.DataFrame) -> Series[bool]:
        return df["issued_ts"] <= df["planned_ts"]

    class Config:
        strict = "filter"
        coerce = False

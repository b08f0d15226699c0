"""``Poses1Hz``: one partition of the resampled 1 Hz series (``LAKE/poses_1hz/date=YYYY-MM-DD``).

Validated as an Arrow table (pandera's pyarrow backend) right before a day is published, so a
partition that breaks a rule is never visible to readers.
"""

from __future__ import annotations

import math

import pandera.pyarrow as pa
import pyarrow as pa_
import pyarrow.compute as pc
from pandera.api.pyarrow.types import PyArrowData

from pincode.core.channels import SERIES

from .arrow_checks import sorted_unique_by_robot_ts

FINITE = {"min_value": -1e7, "max_value": 1e7}


def _finite(table: pa_.Table, column: str) -> bool:
    values = table[column]
    return bool(pc.all(pc.is_finite(values)).as_py() is not False) and values.null_count == 0


#: ``ts`` columns: microseconds since the epoch, in UTC (a name, so that the annotation holds no string literal).
TS_US_UTC = pa_.timestamp("us", tz="UTC")


class Poses1Hz(pa.DataFrameModel):
    """A day of resampled poses: one row per robot and whole UTC second, sorted by ``robot_id, ts``."""

    robot_id: pa_.string() = pa.Field(nullable=False, description="robot identifier")
    ts: TS_US_UTC = pa.Field(nullable=False, description="sample instant, a whole UTC second")
    x: pa_.float64() = pa.Field(nullable=False, in_range=FINITE, description="position east [m], site frame")
    y: pa_.float64() = pa.Field(nullable=False, in_range=FINITE, description="position north [m], site frame")
    theta: pa_.float64() = pa.Field(
        nullable=False,
        in_range={"min_value": -math.pi, "max_value": math.pi},
        description="heading [rad], wrapped to (-pi, pi]",
    )
    v: pa_.float64() = pa.Field(nullable=False, in_range=FINITE, description="linear velocity along the heading [m/s]")
    omega: pa_.float64() = pa.Field(nullable=False, in_range=FINITE, description="angular velocity [rad/s]")
    segment_id: pa_.int64() = pa.Field(
        nullable=False, description="contiguous segment: epoch second of the segment's first sample"
    )
    derived_controls: pa_.bool_() = pa.Field(
        nullable=False, description="True when v, omega were derived from the pose splines"
    )

    @pa.dataframe_check(error="every value of x, y, theta, v, omega is finite")
    def all_finite(cls, data: PyArrowData) -> bool:
        return all(_finite(data.table, c) for c in SERIES)

    @pa.dataframe_check(error="ts is on whole seconds")
    def whole_seconds(cls, data: PyArrowData) -> bool:
        us = pc.cast(data.table["ts"], pa_.int64())
        return (
            data.table.num_rows == 0
            or pc.max(pc.abs(pc.subtract(us, pc.multiply(pc.divide(us, 1_000_000), 1_000_000)))).as_py() == 0
        )

    @pa.dataframe_check(error="rows sorted by (robot_id, ts) with one row per key")
    def sorted_unique(cls, data: PyArrowData) -> bool:
        return sorted_unique_by_robot_ts(data.table)

    class Config:
        strict = True
        ordered = True


SCHEMA = pa_.schema(
    [
        ("robot_id", pa_.string()),
        ("ts", pa_.timestamp("us", tz="UTC")),
        ("x", pa_.float64()),
        ("y", pa_.float64()),
        ("theta", pa_.float64()),
        ("v", pa_.float64()),
        ("omega", pa_.float64()),
        ("segment_id", pa_.int64()),
        ("derived_controls", pa_.bool_()),
    ]
)
"""The Arrow schema of a ``poses_1hz`` partition, in column order."""

"""``Poses``: one published day of the lake's raw poses (``LAKE/poses/date=YYYY-MM-DD/part-0.parquet``).

Validated as an Arrow table (pandera's pyarrow backend) in the staging step, right before the
day is swapped in, so a partition that breaks a rule never becomes visible.
"""

from __future__ import annotations

import math

import pandera.pyarrow as pa
import pyarrow as pa_
import pyarrow.compute as pc
from pandera.api.pyarrow.types import PyArrowData

from pincode.core.channels import SERIES

from .arrow_checks import sorted_unique_by_robot_ts


def _finite(table: pa_.Table, column: str) -> bool:
    """Every non-null value of ``column`` is finite."""
    values = table[column]
    return table.num_rows == 0 or pc.all(pc.is_finite(values)).as_py() is not False


#: ``ts`` columns: microseconds since the epoch, in UTC (a name, so that the annotation holds no string literal).
TS_US_UTC = pa_.timestamp("us", tz="UTC")


class Poses(pa.DataFrameModel):
    """A day of validated poses: one row per ``(robot_id, ts)``, sorted by ``robot_id, ts``."""

    robot_id: pa_.string() = pa.Field(nullable=False, description="robot identifier")
    ts: TS_US_UTC = pa.Field(nullable=False, description="record instant, UTC [s, us resolution]")
    x: pa_.float64() = pa.Field(nullable=False, description="position east in the site frame [m]")
    y: pa_.float64() = pa.Field(nullable=False, description="position north in the site frame [m]")
    theta: pa_.float64() = pa.Field(
        nullable=False,
        in_range={"min_value": -math.pi, "max_value": math.pi},
        description="heading, wrapped to (-pi, pi] [rad]",
    )
    v: pa_.float64() = pa.Field(
        nullable=True, description="odometry linear velocity [m/s]; null when the source had none"
    )
    omega: pa_.float64() = pa.Field(
        nullable=True, description="odometry angular velocity [rad/s]; null when the source had none"
    )
    source_file: pa_.string() = pa.Field(nullable=False, description="path of the source file the row was kept from")

    @pa.dataframe_check(error="x, y, theta, v, omega are finite")
    def all_finite(cls, data: PyArrowData) -> bool:
        return all(_finite(data.table, c) for c in SERIES)

    @pa.dataframe_check(error="theta > -pi (the wrap is (-pi, pi])")
    def theta_open_below(cls, data: PyArrowData) -> bool:
        return data.table.num_rows == 0 or pc.min(data.table["theta"]).as_py() > -math.pi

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
        ("source_file", pa_.string()),
    ]
)
"""The Arrow schema of a ``poses`` partition, in column order (the ``date`` is the folder name)."""

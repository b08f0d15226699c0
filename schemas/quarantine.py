"""``Quarantine``: every source row that did not become a pose, and every file rejected whole.

``LAKE/quarantine/date=YYYY-MM-DD/part-0.parquet`` holds the rows of one day that were not kept
(re-published with the day); ``LAKE/quarantine/undated/part-<sha256>.parquet`` holds a source
file's rows without a usable timestamp, or one row for a file rejected whole (``file_row`` null).

``action`` says what happened: ``dropped`` (a copy of a kept row, counted as a duplicate, not an
error: ``duplicate_exact``, same key and same values, or ``duplicate_merged``, same key and values
except where one copy has a null, whose values were merged into the kept row) or ``quarantined``
(the row broke ``rule``). So the landing files' rows are exactly the ``poses`` view plus this table.
"""

from __future__ import annotations

import pandera.pyarrow as pa
import pyarrow as pa_
import pyarrow.compute as pc
from pandera.api.pyarrow.types import PyArrowData

#: Rules for files rejected whole (docs/input-format.md): unreadable files (:mod:`pincode.lake.read`)
#: and files in the wrong units (:mod:`pincode.lake.units`).
FILE_RULES = (
    "file_empty",
    "file_wrong_format",
    "file_truncated",
    "file_unreadable",
    "file_missing_columns",
    "file_ts_not_seconds",
    "file_xy_not_metres",
    "file_theta_not_radians",
)
#: Rules decided per day across all of the day's files.
KEY_RULES = ("duplicate_exact", "duplicate_merged", "conflicting_duplicate")
ACTIONS = ("dropped", "quarantined")


#: ``ts`` columns: microseconds since the epoch, in UTC (a name, so that the annotation holds no string literal).
TS_US_UTC = pa_.timestamp("us", tz="UTC")


class Quarantine(pa.DataFrameModel):
    """Rejected rows and files, with the rule each broke, its source file and the run that found it."""

    date: pa_.date32() = pa.Field(
        nullable=True, description="UTC day of the row; null: no usable timestamp or a whole file"
    )
    action: pa_.string() = pa.Field(
        nullable=False, isin=list(ACTIONS), description="dropped (exact or merged duplicate) or quarantined"
    )
    rule: pa_.string() = pa.Field(nullable=False, description="the rule broken, e.g. not_finite, file_truncated")
    detail: pa_.string() = pa.Field(nullable=True, description="human-readable reason (column, value, limit)")
    source_file: pa_.string() = pa.Field(nullable=False, description="path of the source file")
    sha256: pa_.string() = pa.Field(nullable=False, description="SHA-256 of the source file's bytes (hex)")
    run_id: pa_.string() = pa.Field(nullable=False, description="ingest run that found it")
    file_row: pa_.int64() = pa.Field(nullable=True, description="0-based row in the source file; null: the whole file")
    robot_id: pa_.string() = pa.Field(nullable=True, description="robot identifier as read")
    ts: TS_US_UTC = pa.Field(nullable=True, description="record instant if it parsed, UTC [s]")
    x: pa_.float64() = pa.Field(nullable=True, description="position east [m] if it parsed")
    y: pa_.float64() = pa.Field(nullable=True, description="position north [m] if it parsed")
    theta: pa_.float64() = pa.Field(nullable=True, description="heading, wrapped [rad] if it parsed")
    v: pa_.float64() = pa.Field(nullable=True, description="linear velocity [m/s] if present")
    omega: pa_.float64() = pa.Field(nullable=True, description="angular velocity [rad/s] if present")
    raw: pa_.string() = pa.Field(nullable=True, description="the row's original values, as text")

    @pa.dataframe_check(error="a whole-file rule has no file_row; a row rule has one")
    def file_rules_have_no_row(cls, data: PyArrowData) -> bool:
        table = data.table
        if table.num_rows == 0:
            return True
        whole = pc.is_in(table["rule"], value_set=pa_.array(FILE_RULES))
        return bool(pc.all(pc.equal(whole, pc.is_null(table["file_row"]))).as_py())

    class Config:
        strict = True
        ordered = True


SCHEMA = pa_.schema(
    [
        ("date", pa_.date32()),
        ("action", pa_.string()),
        ("rule", pa_.string()),
        ("detail", pa_.string()),
        ("source_file", pa_.string()),
        ("sha256", pa_.string()),
        ("run_id", pa_.string()),
        ("file_row", pa_.int64()),
        ("robot_id", pa_.string()),
        ("ts", pa_.timestamp("us", tz="UTC")),
        ("x", pa_.float64()),
        ("y", pa_.float64()),
        ("theta", pa_.float64()),
        ("v", pa_.float64()),
        ("omega", pa_.float64()),
        ("raw", pa_.string()),
    ]
)
"""The Arrow schema of a quarantine file, in column order."""

#: Landed fragments (``LAKE/landed/date=D/<sha256>.parquet``): every row of one file for one day,
#: ``rule`` null when the row passed the row rules (key rules are applied at publish time).
LANDED_SCHEMA = pa_.schema([f for f in SCHEMA if f.name not in ("date", "action")])

"""Rows of one published lake day, counted from the Parquet footers (no data page is read).

``ingest-month`` checks each day it published this way, one day per task and in parallel: the count
needs no DuckDB connection and no catalog, only the day's files (:mod:`pincode.lake.layout`).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
from pathlib import Path

from pincode.lake.layout import POSES, QUARANTINE, day_dir


@dataclasses.dataclass(frozen=True)
class DayRows:
    """Row counts of one lake day, as its Parquet footers declare them."""

    day: str
    """The day, ``YYYY-MM-DD`` (UTC)."""
    poses_rows: int
    """Published pose records of the day (``LAKE/poses/date=DAY``)."""
    quarantine_rows: int
    """Records of the day that were not kept (``LAKE/quarantine/date=DAY``)."""


def published_files(lake: str | Path, table: str, day: dt.date) -> list[Path]:
    """The published Parquet files of ``table`` on ``day``, sorted; names starting with a dot (work in
    progress) are skipped; [] when the day has no folder."""
    folder = day_dir(Path(lake), table, day)
    return sorted(f for f in folder.glob("*.parquet") if not f.name.startswith("."))


def day_rows(lake: str | Path, day: str) -> DayRows:
    """Rows of ``poses`` and ``quarantine`` on ``day`` (``YYYY-MM-DD``) of ``lake``, from the files' footers.

    Read-only (safe beside other readers). A bad ``day`` raises ``ConfigError`` naming it; an unreadable
    file raises ``DataError`` naming the file.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from pincode.core.errors import ConfigError, DataError

    try:
        date = dt.date.fromisoformat(day)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"day: expected YYYY-MM-DD, got {day!r}") from exc
    counts = {}
    for table in (POSES, QUARANTINE):
        total = 0
        for path in published_files(lake, table, date):
            try:
                total += pq.read_metadata(path).num_rows
            except (OSError, pa.ArrowInvalid) as exc:
                raise DataError(f"{path}: cannot read the Parquet footer: {exc}") from exc
        counts[table] = total
    return DayRows(day=day, poses_rows=counts[POSES], quarantine_rows=counts[QUARANTINE])

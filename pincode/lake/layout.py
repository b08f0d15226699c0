"""Where things live under a lake root (docs/lake.md, docs/architecture.md "Lake layout").

```
LAKE/
  poses/date=YYYY-MM-DD/part-0.parquet         published poses, one file per day (schemas.poses)
  quarantine/date=YYYY-MM-DD/part-0.parquet    rows of that day that were not kept (schemas.quarantine)
  quarantine/undated/part-<sha256>.parquet     whole rejected files, rows without a usable timestamp
  landed/date=YYYY-MM-DD/<sha256>.parquet      every row of one source file for one day, with its
                                               rule (null: passed): what a day is re-published from
  catalog.duckdb                               files, file_days, partitions, runs (ingest process only)
  .staging/                                    work in progress; removed by the next ingest
```
Readers glob ``date=*/part-*.parquet``: DuckDB's ``*`` also matches names starting with a dot,
so the ``part-`` prefix is what keeps temporary files out of a glob.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

POSES = "poses"
QUARANTINE = "quarantine"
LANDED = "landed"
UNDATED = "undated"
STAGING = ".staging"
CATALOG = "catalog.duckdb"
PART = "part-0.parquet"
DATE_PREFIX = "date="
"""How a day partition's name starts (Hive style: ``date=YYYY-MM-DD``)."""
DAY_GLOB = f"{DATE_PREFIX}*"
"""Every day partition of a table (``LAKE/<table>/date=*``)."""


def day_name(day: dt.date) -> str:
    """``date=YYYY-MM-DD``: the one spelling of a day partition's name (a folder, or a landed day's file stem)."""
    return f"{DATE_PREFIX}{day.isoformat()}"


def day_of_name(name: str) -> dt.date | None:
    """The day of a partition named ``date=YYYY-MM-DD`` (:func:`day_name`); None for any other name."""
    if not name.startswith(DATE_PREFIX):
        return None
    try:
        return dt.date.fromisoformat(name[len(DATE_PREFIX) :])
    except ValueError:
        return None


def day_dir(lake: Path, table: str, day: dt.date) -> Path:
    """``LAKE/<table>/date=YYYY-MM-DD``."""
    return Path(lake) / table / day_name(day)


def landed_fragment(lake: Path, day: dt.date, sha256: str) -> Path:
    """The landed rows of one source file (by content hash) for one day."""
    return day_dir(lake, LANDED, day) / f"{sha256}.parquet"


def undated_quarantine(lake: Path, sha256: str) -> Path:
    """Quarantine of one source file's rows that have no usable timestamp (or the whole file)."""
    return Path(lake) / QUARANTINE / UNDATED / f"part-{sha256}.parquet"


def staging_root(lake: Path) -> Path:
    """``LAKE/.staging``: per-run work folders (same filesystem as the lake, so renames are atomic)."""
    return Path(lake) / STAGING


def catalog_path(lake: Path) -> Path:
    """``LAKE/catalog.duckdb``."""
    return Path(lake) / CATALOG

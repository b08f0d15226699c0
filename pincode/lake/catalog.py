"""The lake's catalog, ``LAKE/catalog.duckdb``: source files, per-day accounting, partitions, runs.

Written only by the ingesting process (its read-write connection also locks out a second ingest);
readers never open it (``pincode sql`` queries the Parquet through in-memory views). The tables
(``sql/catalog_table_*.sql``):

- ``files``: one row per source file version ``(path, sha256)`` with status, reason and
  ``rows_in = rows_kept + rows_duplicate + rows_quarantined`` (``rows_duplicate``: copies dropped for a
  kept copy of their key, exact or merged, see :mod:`pincode.lake.publish`);
- ``file_days``: the same accounting per file version and UTC day (null day: rows without a usable
  timestamp, or a file rejected whole);
- ``partitions``: the published days (rows, robots, bytes, SHA-256 of the part file);
- ``dirty_days``: days whose inputs changed and that still have to be published;
- ``runs``: one row per ingest run.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
from pathlib import Path

import duckdb

from pincode.core.errors import DataError
from pincode.core.faults import fault_point
from pincode.core.sqlfiles import load_sql
from pincode.lake import layout
from pincode.lake.duck import connect

TABLES = ("runs", "files", "file_days", "partitions", "dirty_days")


@dataclasses.dataclass(frozen=True)
class FileRecord:
    """A catalog ``files`` row (the columns planning needs)."""

    path: str
    sha256: str
    status: str


def open_catalog(lake: Path) -> duckdb.DuckDBPyConnection:
    """The read-write catalog connection, tables created if new; a clear error if another ingest holds it."""
    path = layout.catalog_path(lake)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        con = connect(path)
    except duckdb.IOException as exc:
        if "lock" in str(exc).lower():
            raise DataError(f"lake {lake}: another ingest is running (catalog {path} is locked)") from exc
        raise DataError(f"lake {lake}: cannot open the catalog {path}: {exc}") from exc
    for table in TABLES:
        con.execute(load_sql(f"catalog_table_{table}"))
    return con


def file_records(con: duckdb.DuckDBPyConnection) -> list[FileRecord]:
    """Every ``files`` row."""
    rows = con.execute(load_sql("catalog_files")).fetchall()
    return [FileRecord(*row) for row in rows]


def live_fragments(con: duckdb.DuckDBPyConnection, day: dt.date) -> list[str]:
    """Content hashes of the live file versions with landed rows on ``day``."""
    return [row[0] for row in con.execute(load_sql("catalog_live_fragments"), {"day": day}).fetchall()]


def dirty_days(con: duckdb.DuckDBPyConnection) -> list[dt.date]:
    """Days waiting to be (re-)published, in order."""
    return [row[0] for row in con.execute(load_sql("catalog_dirty_days")).fetchall()]


def days_of(con: duckdb.DuckDBPyConnection, sha256: str) -> list[dt.date]:
    """The days on which a file version landed rows."""
    return [row[0] for row in con.execute(load_sql("catalog_days_of_file"), {"sha256": sha256}).fetchall()]


def last_run_id(con: duckdb.DuckDBPyConnection) -> str | None:
    """The greatest run id recorded, or None for a new lake."""
    return con.execute(load_sql("catalog_last_run")).fetchall()[0][0]


def transaction(con: duckdb.DuckDBPyConnection):
    """``with transaction(con):`` commits on success, rolls back on an exception."""
    return _Transaction(con)


class _Transaction:
    def __init__(self, con: duckdb.DuckDBPyConnection) -> None:
        self.con = con

    def __enter__(self) -> duckdb.DuckDBPyConnection:
        self.con.execute("begin transaction")
        return self.con

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type:
            self.con.execute("rollback")
            return
        try:
            fault_point("lake.catalog.before_commit")
            self.con.execute("commit")
        except BaseException:  # a failed commit (disk full) must not leave the transaction open
            try:
                self.con.execute("rollback")
            except duckdb.Error:  # DuckDB may have ended it already
                pass
            raise

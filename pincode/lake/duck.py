"""The one module that opens DuckDB connections.

Every connection is set to UTC (``SET TimeZone='UTC'``, so ``timestamptz`` buckets and Arrow types
are UTC) with the progress bar off (it prints to stderr even off a TTY). The lake of record is
Parquet; ``catalog.duckdb`` is written only by the single ingesting process, and readers use
:func:`connect_readonly_views` (an in-memory database with the ``sql/`` views over the lake's
Parquet globs) so that ad-hoc SQL never blocks a running ingest.
"""

from __future__ import annotations

from pathlib import Path

import duckdb


def connect(
    path: str | Path | None = None, read_only: bool = False, threads: int | None = None
) -> duckdb.DuckDBPyConnection:
    """A configured DuckDB connection: in-memory when ``path`` is None, else the database file."""
    con = duckdb.connect(str(path) if path is not None else ":memory:", read_only=read_only)
    con.execute("SET TimeZone='UTC'")
    con.execute("SET enable_progress_bar=false")
    if threads is not None:
        con.execute(f"SET threads={int(threads)}")
    return con

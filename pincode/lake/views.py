"""``open_lake``: an in-memory DuckDB connection with every ``sql/views_<name>.sql`` over the lake.

The mechanism, shared by every area that adds a view (the lake's ``poses`` and ``quarantine``, the
dataset's ``poses_1hz`` and ``windows``):

- a view file is ``sql/views_<name>.sql``, one ``create or replace view <name> as ...`` statement
  reading Parquet through a glob rooted at the placeholder ``{lake}``, which is replaced by the
  lake root as a quoted SQL literal (``read_parquet({lake} || '/poses/date=*/part-*.parquet', ...)``);
- its first line declares the view's columns, ``-- columns: name TYPE, name TYPE, ...``. When the
  glob matches no file yet (a new lake, a table not built yet), DuckDB cannot bind the query, so
  the view is created empty from that line instead (``select NULL::TYPE as name ... where false``):
  queries still run and return no rows, with the right columns and types;
- globs should end in ``part-*.parquet``: DuckDB's ``*`` also matches dot-names, and the ``part-``
  prefix is what keeps temporary files (``.tmp-*``) out.

The connection never touches ``catalog.duckdb``, so ad-hoc SQL never blocks (or is blocked by) an
ingest. A view is re-evaluated at each query, so days published after :func:`open_lake` appear,
except in a view created empty (reopen the lake to see a table that appeared since).
"""

from __future__ import annotations

import logging
import re
import time
from pathlib import Path

import duckdb

from pincode.core.errors import DataError
from pincode.core.sqlfiles import SQL_DIR, load_sql, sql_string_literal
from pincode.lake.duck import connect

log = logging.getLogger("pincode.lake")
_COLUMNS = re.compile(r"^--\s*columns:\s*(.+)$", re.MULTILINE)
_NAME = re.compile(r"create\s+(?:or\s+replace\s+)?view\s+(\w+)", re.IGNORECASE)


def view_names() -> list[str]:
    """The views defined in ``sql/`` (``views_<name>.sql``), sorted."""
    return sorted(p.stem.removeprefix("views_") for p in SQL_DIR.glob("views_*.sql"))


def declared_columns(text: str, source: str) -> list[tuple[str, str]]:
    """The ``-- columns:`` line of a view file as ``[(name, type)]``."""
    match = _COLUMNS.search(text)
    if not match:
        raise DataError(f"{source}: a view file needs a first line '-- columns: name TYPE, ...'")
    columns = []
    for item in match.group(1).split(","):
        parts = item.strip().split(None, 1)
        if len(parts) != 2:
            raise DataError(f"{source}: cannot read column {item.strip()!r} in the '-- columns:' line")
        columns.append((parts[0], parts[1]))
    return columns


def empty_view_sql(name: str, columns: list[tuple[str, str]]) -> str:
    """``create or replace view name as select NULL::TYPE as col, ... where false``."""
    select = ", ".join(f"NULL::{typ} as {col}" for col, typ in columns)
    return f"create or replace view {name} as select {select} where false"


def create_view(con: duckdb.DuckDBPyConnection, name: str, lake: Path) -> bool:
    """Create view ``name`` from ``sql/views_<name>.sql``; returns False when it was created empty."""
    text = load_sql(f"views_{name}")
    source = f"sql/views_{name}.sql"
    found = _NAME.search(text)
    if not found or found.group(1) != name:
        raise DataError(f"{source}: must create the view {name!r}")
    statement = text.replace("{lake}", sql_string_literal(Path(lake).resolve().as_posix()))
    try:
        con.execute(statement)
        return True
    except duckdb.IOException as exc:
        if "No files found" not in str(exc):
            raise DataError(f"{source}: cannot create view {name}: {exc}") from exc
    try:
        columns = declared_columns(text, source)
    except DataError as exc:
        log.warning("view %s not created: its files do not exist yet and %s", name, exc)
        return False
    con.execute(empty_view_sql(name, columns))
    return False


SWAP_ERRORS = (duckdb.IOException, duckdb.InvalidInputException)
"""Error types (besides plain ``duckdb.Error``) that a day swapped in during a read can cause."""


def fetch_consistent(
    con: duckdb.DuckDBPyConnection, text: str, params: dict | None = None, attempts: int = 5
) -> tuple[list[str], list[tuple]]:
    """``(columns, rows)`` of a read statement over the views, rerun if an ingest swapped a day in during it.

    DuckDB opens a Parquet file more than once per query (its footer at bind time, its data at scan
    time), so a day folder exchanged in between fails the read ("Prefetch registered for bytes
    outside file", a thrift "don't know what type" or "Invalid data"). The exchange is atomic, so
    the statement is run again, up to ``attempts`` times 20-100 ms apart; each attempt sees whole
    days. Parser, binder and other errors are raised at once.
    """
    attempt = 1
    while True:
        try:
            relation = con.sql(text, params=params or None)
            if relation is None:
                return [], []
            return list(relation.columns), relation.fetchall()
        except duckdb.Error as exc:
            if attempt >= attempts or not (type(exc) is duckdb.Error or isinstance(exc, SWAP_ERRORS)):
                raise
            log.debug("read failed (%s); a day was probably swapped in during it, retrying", str(exc)[:120])
            time.sleep(0.02 * attempt)
            attempt += 1


def open_lake(lake_root: str | Path) -> duckdb.DuckDBPyConnection:
    """An in-memory DuckDB connection (UTC) with every lake view created over ``lake_root``.

    The connection is always in-memory and the lake's files are only read through it.
    Raises :class:`DataError` if ``lake_root`` is not a folder.
    """
    lake = Path(lake_root)
    if not lake.is_dir():
        raise DataError(f"--lake {lake}: no such folder (run `pincode ingest` first)")
    con = connect()
    for name in view_names():
        create_view(con, name, lake)
    return con

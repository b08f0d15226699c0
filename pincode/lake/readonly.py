"""Read-only ad-hoc SQL over the lake: an engine-level lock plus a statement-type check.

Two layers, both needed (DuckDB 2.0):

- :func:`lock_read_only` locks the connection down once the views exist:
  ``allowed_directories = [<lake root>/]``, ``enable_external_access = false`` (no file outside the
  lake, no ``ATTACH`` of a file, no ``INSTALL``/``LOAD``, no secrets) and ``lock_configuration =
  true`` (no ``SET`` can undo it). The views' Parquet globs still read, because the lake root is
  allowed. The gotcha: an allowed directory is allowed for *writing* too, so ``COPY ... TO`` into
  the lake would pass the engine;
- :func:`check_read_statement` therefore admits only ``SELECT`` statements (with ``DESCRIBE``,
  ``SHOW``, ``SUMMARIZE``, ``FROM ...`` and ``VALUES``, which DuckDB parses as ``SELECT``) and
  ``EXPLAIN`` of one. ``EXPLAIN ANALYZE`` *executes* the explained statement, so the statement
  under an ``EXPLAIN`` is checked too. This is also the clear first error for ``COPY``, ``CREATE``,
  ``ATTACH``, ``INSTALL``, ``SET``...: it names the statement type before DuckDB runs anything.
"""

from __future__ import annotations

from pathlib import Path

import duckdb

from pincode.core.errors import PincodeError
from pincode.core.sqlfiles import sql_string_literal

READ_TYPES = (duckdb.StatementType.SELECT,)
"""Statement types ``pincode sql`` runs (``EXPLAIN`` is admitted when what it explains is one)."""


def lock_read_only(con: duckdb.DuckDBPyConnection, lake_root: str | Path) -> None:
    """Restrict ``con`` to reading files under ``lake_root`` and freeze its configuration.

    Call it after the views are created (creating a view is itself refused afterwards only by
    :func:`check_read_statement`; the engine lock is about files, extensions and settings).
    """
    root = Path(lake_root).resolve().as_posix().rstrip("/") + "/"
    con.execute(f"SET allowed_directories = [{sql_string_literal(root)}]")
    con.execute("SET enable_external_access = false")
    con.execute("SET lock_configuration = true")


def _explained(con: duckdb.DuckDBPyConnection, statement) -> duckdb.StatementType | None:
    """The type of the statement under an ``EXPLAIN [ANALYZE | VERBOSE | (options)] ...``, or None.

    The explained statement is the leftmost suffix of the text, starting at a token after
    ``EXPLAIN``, that DuckDB parses as exactly one statement (option words and lists do not parse).
    """
    text = statement.query
    raw = text.encode("utf-8")  # the tokenizer's offsets count bytes, not characters
    tokens = [offset for offset, kind in duckdb.tokenize(text) if kind != duckdb.token_type.comment]
    for offset in tokens[1:]:  # tokens[0] is EXPLAIN itself
        try:
            inner = con.extract_statements(raw[offset:].decode("utf-8"))
        except duckdb.Error:
            continue
        return inner[0].type if len(inner) == 1 else None
    return None


def _name(kind: duckdb.StatementType) -> str:
    name = str(kind).rsplit(".", 1)[-1]
    return "INSTALL/LOAD" if name == "LOAD" else name  # DuckDB parses INSTALL as a LOAD statement


def check_read_statement(con: duckdb.DuckDBPyConnection, text: str) -> None:
    """Raise :class:`PincodeError` unless ``text`` is exactly one read statement.

    Raises:
        PincodeError: no statement, more than one, or one of another type (named in the message).
        duckdb.ParserException: ``text`` does not parse (the caller reports it as an SQL error).
    """
    statements = con.extract_statements(text)
    if not statements:
        raise PincodeError("pincode sql: no SQL statement given")
    if len(statements) > 1:
        raise PincodeError(f"pincode sql runs one statement; got {len(statements)} (remove the extra ';')")
    kind = statements[0].type
    if kind == duckdb.StatementType.EXPLAIN:
        inner = _explained(con, statements[0])
        if inner in READ_TYPES:
            return
        what = f"EXPLAIN of {_name(inner)}" if inner is not None else "this EXPLAIN"
    elif kind in READ_TYPES:
        return
    else:
        what = _name(kind)
    raise PincodeError(
        f"pincode sql is read-only: refused {what} "
        "(it runs only SELECT, DESCRIBE, SHOW, SUMMARIZE and EXPLAIN of a SELECT)"
    )

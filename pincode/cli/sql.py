"""``pincode sql [QUERY | -f FILE | --name NAME] --lake LAKE [--format table|csv|json] [--param k=v ...]``.

Runs one read statement over the lake's views (``poses``, ``quarantine``, ``poses_1hz``, ``windows``)
in an in-memory DuckDB (:func:`pincode.lake.views.open_lake`): it never opens ``catalog.duckdb``, so
it works while an ingest runs and never blocks one. It is read-only for real
(:mod:`pincode.lake.readonly`): only ``SELECT`` (and ``EXPLAIN`` of one) runs, and the connection
can read no file outside the lake, attach nothing, load no extension and change no setting. There
is no ``--write`` flag (the lake is written only by ``pincode ingest``). ``--name`` runs
``sql/<NAME>.sql`` (``--list`` shows the analyst queries). Values go in as parameters: ``--param robot="o'brien"`` binds
``$robot``; every ``$name`` in the statement needs one, unless a ``-- defaults: name=value, ...``
comment in the statement gives it a default.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import json
import math
import re
from pathlib import Path

import click

from pincode.cli.json_out import json_option, to_stdout, write_json_text
from pincode.core.errors import PincodeError

ANALYST_PREFIXES = ("quality_", "activity_", "distance_", "top_movers")
_PARAM = re.compile(r"(?<![\w$:])\$([A-Za-z_]\w*)")


def statement_params(text: str) -> list[str]:
    """Names of the ``$name`` parameters in ``text`` (comments and string literals ignored)."""
    stripped = re.sub(r"--[^\n]*", "", text)
    stripped = re.sub(r"'(?:[^']|'')*'", "''", stripped)
    return sorted(set(_PARAM.findall(stripped)))


_DEFAULTS = re.compile(r"^--\s*defaults:\s*(.+)$", re.MULTILINE)


def statement_defaults(text: str) -> dict[str, str]:
    """Default parameter values from a ``-- defaults: name=value, ...`` comment line."""
    match = _DEFAULTS.search(text)
    if not match:
        return {}
    return parse_params(tuple(p.strip() for p in match.group(1).split(",") if p.strip()))


def parse_params(pairs: tuple[str, ...]) -> dict[str, str]:
    """``("k=v", ...)`` to a dict; a clear error for a pair without ``=``."""
    out = {}
    for pair in pairs:
        if "=" not in pair:
            raise PincodeError(f"--param {pair!r}: expected NAME=VALUE")
        key, value = pair.split("=", 1)
        out[key.strip()] = value
    return out


def _cell(value) -> str:
    if value is None:
        return "NULL"
    if isinstance(value, float):
        return "NaN" if math.isnan(value) else f"{value:.6g}"
    if isinstance(value, dt.datetime):
        return value.isoformat(sep=" ")
    return str(value)


def format_table(columns: list[str], rows: list[tuple]) -> str:
    """An aligned text table (numbers right-aligned) with a row count."""
    cells = [[_cell(v) for v in row] for row in rows]
    widths = [max([len(c)] + [len(r[i]) for r in cells]) for i, c in enumerate(columns)]
    numeric = [
        all(isinstance(row[i], (int, float)) and not isinstance(row[i], bool) for row in rows if row[i] is not None)
        and rows != []
        for i in range(len(columns))
    ]

    def line(values: list[str]) -> str:
        return "  ".join(v.rjust(w) if num else v.ljust(w) for v, w, num in zip(values, widths, numeric)).rstrip()

    out = [line(columns), line(["-" * w for w in widths])] + [line(r) for r in cells]
    out.append(f"({len(rows)} row{'s' if len(rows) != 1 else ''})")
    return "\n".join(out)


def format_csv(columns: list[str], rows: list[tuple]) -> str:
    """CSV with a header."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows(
        [
            ["" if v is None else (v.isoformat() if isinstance(v, (dt.date, dt.datetime)) else v) for v in row]
            for row in rows
        ]
    )
    return buffer.getvalue().rstrip("\n")


def format_json(columns: list[str], rows: list[tuple]) -> str:
    """A JSON list of objects (dates and timestamps as ISO-8601 text, NaN/inf as null)."""

    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, (dt.date, dt.datetime)):
            return v.isoformat()
        return v

    return json.dumps([{c: clean(v) for c, v in zip(columns, row)} for row in rows], indent=2, default=str)


def run_query(lake: str | Path, text: str, params: dict[str, str]) -> tuple[list[str], list[tuple]]:
    """Run the one read statement ``text`` over the lake's views with ``params``; returns ``(columns, rows)``.

    Read-only for real (:mod:`pincode.lake.readonly`): the connection may read only files under
    ``lake`` and its settings are locked, and anything but ``SELECT`` (or ``EXPLAIN`` of one) is
    refused before it runs. Raises :class:`PincodeError` naming the refused statement type, the
    file outside the lake, a missing ``--param``, or DuckDB's error.
    """
    import duckdb

    from pincode.lake.readonly import check_read_statement, lock_read_only
    from pincode.lake.views import fetch_consistent, open_lake

    needed = statement_params(text)
    params = {**statement_defaults(text), **params}
    missing = [n for n in needed if n not in params]
    if missing:
        raise PincodeError("the query needs " + ", ".join(f"--param {n}=..." for n in missing))
    unused = sorted(set(params) - set(needed))
    if unused:
        raise PincodeError(
            f"--param {', '.join(unused)}: not used by the query (it takes: {', '.join(needed) or 'none'})"
        )
    con = open_lake(lake)
    try:
        lock_read_only(con, lake)
        check_read_statement(con, text)
        return fetch_consistent(con, text, params)
    except duckdb.PermissionException as exc:  # the engine lock: a file outside the lake, an extension
        first = str(exc).splitlines()[0]
        raise PincodeError(f"pincode sql is read-only and reads only the lake {Path(lake).resolve()}: {first}") from exc
    except duckdb.Error as exc:
        raise PincodeError(f"SQL error: {exc}") from exc
    finally:
        con.close()


@click.command(name="sql")
@click.argument("query", required=False)
@click.option(
    "-f", "--file", "file", type=click.Path(exists=True, dir_okay=False), help="Read the statement from FILE."
)
@click.option("--name", default=None, help="Run sql/<NAME>.sql (see --list).")
@click.option("--list", "list_queries", is_flag=True, help="List the named analyst queries and exit.")
@click.option("--lake", default="data/lake", show_default=True, help="Lake root folder.")
@click.option("--format", "fmt", type=click.Choice(["table", "csv", "json"]), default="table", show_default=True)
@click.option("--param", "params", multiple=True, help="Bind $NAME: --param NAME=VALUE (repeatable).")
@json_option("the rows (a list of objects, as --format json)")
def command(
    query: str | None,
    file: str | None,
    name: str | None,
    list_queries: bool,
    lake: str,
    fmt: str,
    params: tuple[str, ...],
    json_path: Path | None,
) -> None:
    """Run one SQL statement over the lake's views (read-only: SELECT only, no file outside the lake)."""
    from pincode.core.sqlfiles import SQL_DIR, load_sql

    if list_queries:
        for path in sorted(SQL_DIR.glob("*.sql")):
            if path.stem.startswith(ANALYST_PREFIXES):
                first = next((ln[2:].strip() for ln in path.read_text().splitlines() if ln.startswith("--")), "")
                names = statement_params(path.read_text())
                click.echo(f"{path.stem}: {first}" + (f" [params: {', '.join(names)}]" if names else ""))
        return
    given = [x for x in (query, file, name) if x]
    if len(given) != 1:
        raise PincodeError("give exactly one of QUERY, -f FILE or --name NAME")
    if file:
        text = Path(file).read_text(encoding="utf-8")
    elif name:
        try:
            text = load_sql(name)
        except FileNotFoundError as exc:
            raise PincodeError(str(exc)) from exc
    else:
        text = query or ""
    columns, rows = run_query(lake, text, parse_params(params))
    if not columns:
        return
    if json_path is not None:
        if not to_stdout(json_path):
            formatter = {"table": format_table, "csv": format_csv, "json": format_json}[fmt]
            click.echo(formatter(columns, rows))
        write_json_text(format_json(columns, rows), json_path)
        return
    formatter = {"table": format_table, "csv": format_csv, "json": format_json}[fmt]
    click.echo(formatter(columns, rows))

"""SQL statements live in the repository's top-level ``sql/`` folder, one statement per file.

Values are always bound as parameters (``?`` or ``$name``), never pasted into the text; only
identifiers that cannot be parameters (a lake path inside ``read_parquet``) are substituted, and
those through :func:`sql_string_literal`.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

SQL_DIR = Path(__file__).resolve().parent.parent / "sql"


@lru_cache(maxsize=None)
def load_sql(name: str) -> str:
    """The text of ``sql/<name>.sql`` (name without suffix); a clear error if it does not exist."""
    path = SQL_DIR / f"{name}.sql"
    if not path.is_file():
        available = ", ".join(sorted(p.stem for p in SQL_DIR.glob("*.sql")))
        raise FileNotFoundError(f"no SQL file {path}; available: {available}")
    return path.read_text(encoding="utf-8")


def sql_string_literal(value: str | Path) -> str:
    """``value`` as a single-quoted SQL literal with quotes doubled (for paths in table functions)."""
    return "'" + str(value).replace("'", "''") + "'"

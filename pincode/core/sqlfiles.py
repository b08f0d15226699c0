"""SQL statements live in the repository's top-level ``sql/`` folder, one statement per file.

The folder ships as package data of ``pincode._sql`` (setup.py), so it is found through
``importlib.resources`` both in a checkout (the editable install maps ``pincode._sql`` to ``sql/``)
and from an installed wheel (``site-packages/pincode/_sql``).

Values are always bound as parameters (``?`` or ``$name``), never pasted into the text; only
identifiers that cannot be parameters (a lake path inside ``read_parquet``) are substituted, and
those through :func:`sql_string_literal`.
"""

from __future__ import annotations

from functools import lru_cache
from importlib.resources import files
from pathlib import Path


def _sql_dir() -> Path:
    """The folder of the statements: package ``pincode._sql`` (a regular package, so a real folder on disk)."""
    try:
        return Path(str(files("pincode._sql"))).resolve()
    except ModuleNotFoundError:  # a checkout on sys.path without the editable install's mapping
        return Path(__file__).resolve().parents[2] / "sql"


SQL_DIR = _sql_dir()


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

"""Finding source files, hashing them, and the time range each declares in its name (docs/input-format.md).

A source is a folder (searched recursively), a single file, or a glob. Accepted suffixes:
``.parquet``, ``.csv``, ``.csv.gz``. A file's *declared range* comes from a date in its name:
``poses_2025-01-03.parquet`` declares that UTC day, ``fleet-2025-01.csv`` that month; a name
without a date declares nothing (the run's range applies).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import glob
import re
from pathlib import Path

from pincode.core.errors import DataError

SUFFIXES = (".parquet", ".csv", ".csv.gz")
_DAY = re.compile(r"(?<!\d)(\d{4})-(\d{2})-(\d{2})(?!\d)")
_MONTH = re.compile(r"(?<!\d)(\d{4})-(\d{2})(?![\d-])")
UTC = dt.timezone.utc


@dataclasses.dataclass(frozen=True)
class SourceFile:
    """One landing file."""

    path: Path
    """Absolute path (its string is the ``source_file`` recorded with every row)."""
    fmt: str
    """``parquet`` or ``csv`` (``.csv.gz`` is csv, decompressed on the fly)."""
    size_bytes: int
    """Size on disk."""
    declared: tuple[dt.datetime, dt.datetime] | None
    """``[start, end)`` in UTC declared by the file name, or None."""


def file_format(path: Path) -> str | None:
    """``parquet``/``csv`` from the suffix, or None when the file is not a pose log."""
    name = path.name.lower()
    if name.endswith(".parquet"):
        return "parquet"
    if name.endswith(".csv") or name.endswith(".csv.gz"):
        return "csv"
    return None


def declared_range(name: str) -> tuple[dt.datetime, dt.datetime] | None:
    """The UTC ``[start, end)`` that a file name declares (a day, else a month), or None."""
    day = _DAY.search(name)
    if day:
        try:
            start = dt.datetime(int(day[1]), int(day[2]), int(day[3]), tzinfo=UTC)
        except ValueError:
            return None
        return start, start + dt.timedelta(days=1)
    month = _MONTH.search(name)
    if month and 1 <= int(month[2]) <= 12:
        start = dt.datetime(int(month[1]), int(month[2]), 1, tzinfo=UTC)
        end = dt.datetime(start.year + (start.month == 12), start.month % 12 + 1, 1, tzinfo=UTC)
        return start, end
    return None


def discover(source: str | Path) -> list[SourceFile]:
    """The pose-log files of ``source`` (folder, file or glob), sorted by path.

    Hidden names (starting with ``.``) are skipped. Raises :class:`DataError` when nothing matches.
    """
    text = str(source)
    root = Path(source)
    if root.is_dir():
        candidates = [p for p in root.rglob("*") if p.is_file()]
    elif root.is_file():
        candidates = [root]
    else:
        candidates = [Path(p) for p in glob.glob(text, recursive=True) if Path(p).is_file()]
        if not candidates:
            raise DataError(f"source {text}: no such folder, file or glob match")
    files = []
    for path in sorted(p.resolve() for p in candidates):
        if any(part.startswith(".") for part in path.parts[-1:]):
            continue
        fmt = file_format(path)
        if fmt is None:
            continue
        files.append(SourceFile(path=path, fmt=fmt, size_bytes=path.stat().st_size, declared=declared_range(path.name)))
    if not files and root.is_file():
        raise DataError(f"source {text}: not a pose log (expected {', '.join(SUFFIXES)})")
    return files


def overlaps(
    declared: tuple[dt.datetime, dt.datetime] | None, start: dt.datetime | None, end: dt.datetime | None
) -> bool:
    """Whether a file's declared range meets the run's ``[start, end)`` (undeclared files always do)."""
    if declared is None:
        return True
    return (start is None or declared[1] > start) and (end is None or declared[0] < end)

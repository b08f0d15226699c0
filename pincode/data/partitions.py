"""Day partitions of the lake (``LAKE/<table>/date=YYYY-MM-DD/*.parquet``, named by
:func:`pincode.lake.layout.day_name`) and their fingerprints.

Readers skip hidden names (``.tmp-*`` staging and trash folders), so a half-written day is never
listed. A fingerprint is a short SHA-256 over what identifies a partition's content.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
from pathlib import Path
from typing import Any

from pincode.lake.layout import day_of_name


def list_days(lake: Path, table: str) -> dict[dt.date, list[Path]]:
    """Published day partitions of ``table``: day -> its Parquet files (sorted), days in order.

    Folders with a malformed ``date=`` value are ignored (they are not partitions this code wrote).
    """
    root = Path(lake) / table
    days: dict[dt.date, list[Path]] = {}
    if not root.is_dir():
        return days
    for folder in sorted(root.iterdir()):
        day = day_of_name(folder.name)
        if day is None or not folder.is_dir():
            continue
        files = sorted(p for p in folder.glob("*.parquet") if not p.name.startswith("."))
        if files:
            days[day] = files
    return dict(sorted(days.items()))


def in_range(days: dict[dt.date, Any], start: dt.date | None, end: dt.date | None) -> dict[dt.date, Any]:
    """The entries of ``days`` with ``start <= day <= end`` (None: open)."""
    return {d: v for d, v in days.items() if (start is None or d >= start) and (end is None or d <= end)}


def file_stat_fingerprint(files: list[Path]) -> list[list[Any]]:
    """Cheap identity of files: name, size and modification time (any rewrite changes it)."""
    out = []
    for path in files:
        st = path.stat()
        out.append([path.parent.name + "/" + path.name, st.st_size, st.st_mtime_ns])
    return out


def digest(value: Any, length: int = 16) -> str:
    """Short SHA-256 of a JSON-able value (sorted keys), ``length`` hex digits."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:length]

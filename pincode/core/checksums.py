"""File checksums, in one place: the lake's ingested files, dataset partitions, model weights."""

from __future__ import annotations

import hashlib
from pathlib import Path


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (:func:`hashlib.file_digest`: read in blocks, never whole)."""
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()

"""Atomic file and folder writes: write under a temporary name, fsync, then rename into place.

A crash at any point leaves either the old content or the new, never a file that looks complete
but is not. Temporary names start with ``.tmp-`` so that globs over published data skip them.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import shutil
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path

from pincode.core.faults import fault_point

TMP_PREFIX = ".tmp-"


def temporary_sibling(path: Path) -> Path:
    """A unique hidden name in the same folder as ``path`` (same filesystem, so rename is atomic)."""
    return path.with_name(f"{TMP_PREFIX}{path.name}.{uuid.uuid4().hex[:8]}")


def fsync_dir(folder: Path) -> None:
    """Flush a folder's entries (the rename itself) to disk."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write ``path``'s content to; on success rename it over ``path``.

    On an exception the temporary file is removed and ``path`` is untouched.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(final)
    try:
        yield tmp
        fault_point("atomic.file.before_replace")
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, final)
        fsync_dir(final.parent)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes_atomic(path, text.encode("utf-8"))


def _exchange_function():
    """``renameat2`` from the C library, or None where it does not exist (non-Linux, old glibc)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        func = libc.renameat2
    except (OSError, AttributeError):
        return None
    func.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    func.restype = ctypes.c_int
    return func


_AT_FDCWD = -100
_RENAME_EXCHANGE = 2
_RENAMEAT2 = None  # resolved on first use (no work at import time)
_RENAMEAT2_RESOLVED = False


def exchange_paths(a: Path, b: Path) -> bool:
    """Atomically swap two existing paths (Linux ``renameat2(RENAME_EXCHANGE)``).

    Returns False, having changed nothing, where the platform or filesystem cannot do it; the
    caller then falls back to a rename-aside. Any other OS error is raised.
    """
    global _RENAMEAT2, _RENAMEAT2_RESOLVED
    if not _RENAMEAT2_RESOLVED:
        _RENAMEAT2, _RENAMEAT2_RESOLVED = _exchange_function(), True
    if _RENAMEAT2 is None:
        return False
    rc = _RENAMEAT2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(err, f"renameat2(RENAME_EXCHANGE) {a} <-> {b}: {os.strerror(err)}")


def replace_dir_atomic(staged: Path, final: Path) -> None:
    """Swap folder ``staged`` into ``final``: readers see the old folder or the new, never a mix.

    On Linux the two folders are exchanged in one ``renameat2(RENAME_EXCHANGE)`` call, so the path
    ``final`` never stops existing: a reader that lists it during the swap sees the complete old
    folder or the complete new one. The old content, now at ``staged``'s name, is then removed.
    Where the exchange is unsupported, the old folder is first renamed aside (a hidden name) and
    the new one renamed in, which leaves a moment in which ``final`` is absent (never mixed).
    ``staged`` must be on the same filesystem as ``final``.
    """
    staged, final = Path(staged), Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    fault_point("atomic.dir.before_swap")
    if final.exists():
        if exchange_paths(staged, final):
            fsync_dir(final.parent)
            if staged.parent != final.parent:
                fsync_dir(staged.parent)
            shutil.rmtree(staged, ignore_errors=True)
            return
        trash = final.with_name(f"{TMP_PREFIX}old-{final.name}.{uuid.uuid4().hex[:8]}")
        os.rename(final, trash)
        os.rename(staged, final)
        fsync_dir(final.parent)
        shutil.rmtree(trash, ignore_errors=True)
        return
    os.rename(staged, final)
    fsync_dir(final.parent)


def remove_dir_atomic(final: Path, trash_dir: Path | None = None) -> None:
    """Remove folder ``final`` in one rename (readers see it whole or not at all), then delete it.

    ``trash_dir`` (same filesystem) receives it before deletion; default: a hidden sibling name.
    """
    final = Path(final)
    if not final.exists():
        return
    if trash_dir is not None:
        Path(trash_dir).mkdir(parents=True, exist_ok=True)
        trash = Path(trash_dir) / f"{TMP_PREFIX}old-{final.name}.{uuid.uuid4().hex[:8]}"
    else:
        trash = final.with_name(f"{TMP_PREFIX}old-{final.name}.{uuid.uuid4().hex[:8]}")
    os.rename(final, trash)
    fsync_dir(final.parent)
    shutil.rmtree(trash, ignore_errors=True)

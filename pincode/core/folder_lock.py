"""One writer per training folder: an exclusive, non-blocking lock beside it.

Two processes that train the same stage (or baseline) into the same folder overwrite each other's
checkpoints and metrics without a word, and a resumed run may continue from the other's steps.
:func:`one_writer` takes an exclusive ``flock`` on ``PARENT/.lock-<name>`` (beside the folder, not in
it, so the folder may be removed and recreated while the lock is held) for as long as the stage runs;
a second process gets a :class:`~pincode.core.errors.PincodeError` naming the folder and the holder's
pid at once instead. The kernel drops the lock when its holder exits, however it exits, so a killed run
leaves nothing to clean up (the empty lock file stays). Without ``fcntl`` (not POSIX) it does nothing.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pincode.core.errors import PincodeError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]


def lock_path(parent: str | Path, name: str) -> Path:
    """The lock file of folder ``parent/name``: ``parent/.lock-<name>``."""
    return Path(parent) / f".lock-{name}"


@contextmanager
def one_writer(parent: str | Path, name: str, what: str, enabled: bool = True) -> Iterator[None]:
    """Hold the lock of ``parent/name`` while the block runs (``enabled`` False: no lock, e.g. a DDP
    rank other than 0, whose rank 0 holds it).

    Raises:
        PincodeError: another process holds it (``what`` says which work was refused).
    """
    if not enabled or fcntl is None:
        yield
        return
    path = lock_path(parent, name)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+", encoding="utf-8") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "a process"
            raise PincodeError(
                f"{what}: {holder} is already writing {Path(parent) / name} (lock {path}); "
                "wait for it to finish or stop it, then run again (with --resume to continue its checkpoint)"
            ) from None
        try:
            handle.seek(0)
            handle.truncate()
            handle.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
            handle.flush()
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)

"""Worker-process counts (``[ingest] workers``, ``[dataset] workers``): their check and where they may start."""

from __future__ import annotations

import logging
import multiprocessing

from pincode.config import require


def require_workers(workers) -> None:
    """ConfigError unless ``workers`` is a whole number of worker processes >= 1 (1: no workers)."""
    require(
        isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1,
        f"workers must be a whole number of worker processes >= 1 (1: no workers), got {workers!r}",
    )


def may_start_workers(workers: int, log: logging.Logger, doing: str) -> bool:
    """False, with a warning on ``log``, in a daemonic process (a Dask or multiprocessing worker), which may
    not start processes; ``doing`` says what runs here instead (e.g. ``"publishing"``)."""
    if multiprocessing.current_process().daemon:
        log.warning(
            "workers = %d ignored: this process is a daemon (a Dask or multiprocessing worker), which may "
            "not start processes; %s here instead (the same bytes)",
            workers,
            doing,
        )
        return False
    return True

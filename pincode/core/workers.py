"""Worker processes (``[ingest] workers``, ``[dataset] workers``): their count's check, where they may
start, and the one ordered pool that lands files and publishes days."""

from __future__ import annotations

import logging
import multiprocessing
import signal
from collections.abc import Callable, Generator
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

from pincode.core.config import require

T = TypeVar("T")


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


def _ignore_sigint() -> None:
    """Worker start: Ctrl-C is the parent's to handle (it stops the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def in_order(
    function: Callable[..., T], jobs: list[tuple[Any, ...]], workers: int, **options: Any
) -> Generator[T, None, None]:
    """``function(*job, **options)`` for each job, ``workers`` at a time in ``spawn``ed worker processes;
    yields the results in the order of ``jobs``.

    A job's error is raised when its turn comes (the jobs before it are yielded first). Closing the
    generator, or an error, cancels the jobs not started and waits for the running ones, so nothing a
    job writes lands after it returns. ``function`` must be importable by name (a module-level function).
    """
    if not jobs:
        return
    pool = ProcessPoolExecutor(
        min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn"), initializer=_ignore_sigint
    )
    try:
        futures = [pool.submit(function, *job, **options) for job in jobs]
        for future in futures:
            yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)

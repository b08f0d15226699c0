"""Publishing dirty days in worker processes (``IngestConfig.workers > 1``).

A day's publish (:func:`pincode.lake.publish.publish_day`: classify, stage, verify, swap) reads
only that day's landed fragments and writes only that day's partitions, so days are independent
until their catalog transaction. :func:`publish_days` runs ``publish_day`` for several days at once
in ``spawn``ed worker processes and hands the results back **in day order**; the ingesting process, the
catalog's only writer, records each one as it comes (:func:`pincode.lake.ingest._publish_dirty`).

The bytes of a day do not depend on which process published it (its output is a function of its
fragments and the run id, DESIGN §3), so the lake is the serial run's. A crash anywhere leaves
days swapped but not recorded still dirty, as in the serial run: the next ingest publishes them
again, byte for byte.
"""

from __future__ import annotations

import datetime as dt
import multiprocessing
import signal
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from pincode.lake.publish import DayResult, publish_day


def _init_worker() -> None:
    """Worker start: Ctrl-C is the parent's to handle (it stops the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def publish_days(
    lake: Path, jobs: list[tuple[dt.date, list[str]]], run_id: str, workers: int, **options
) -> Iterator[DayResult]:
    """``publish_day(lake, day, shas, run_id, **options)`` for each ``(day, shas)`` of ``jobs``,
    ``workers`` days at a time in worker processes; yields the results in the order of ``jobs``.

    A day's error is raised when its turn comes (the days before it are yielded first). Closing
    the generator, or an error, cancels the days not started and waits for the running ones, so
    nothing writes into the lake once it returns.
    """
    if not jobs:
        return
    pool = ProcessPoolExecutor(
        min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker
    )
    try:
        futures = [pool.submit(publish_day, lake, day, shas, run_id, **options) for day, shas in jobs]
        for future in futures:
            yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)

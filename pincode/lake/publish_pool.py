"""Publishing dirty days in worker processes (``IngestConfig.workers > 1``).

A day's publish (:func:`pincode.lake.publish.publish_day`: classify, stage, verify, swap) reads
only that day's landed fragments and writes only that day's partitions, so days are independent
until their catalog transaction. :func:`publish_days` runs ``publish_day`` for several days at once
in ``spawn``ed worker processes and hands the results back **in day order**; the ingesting process, the
catalog's only writer, records each one as it comes (:func:`pincode.lake.ingest._publish_dirty`).

The bytes of a day do not depend on which process published it (its output is a function of its
fragments and the run id, docs/lake.md), so the lake is the serial run's. A crash anywhere leaves
days swapped but not recorded still dirty, as in the serial run: the next ingest publishes them
again, byte for byte.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Generator
from pathlib import Path

from pincode.core.workers import in_order
from pincode.lake.publish import DayResult, publish_day


def publish_days(
    lake: Path, jobs: list[tuple[dt.date, list[str]]], run_id: str, workers: int, **options
) -> Generator[DayResult, None, None]:
    """``publish_day(lake, day, shas, run_id, **options)`` for each ``(day, shas)`` of ``jobs``,
    ``workers`` days at a time in worker processes; yields the results in the order of ``jobs``.

    A day's error is raised when its turn comes (the days before it are yielded first). Closing
    the generator, or an error, cancels the days not started and waits for the running ones, so
    nothing writes into the lake once it returns.
    """
    return in_order(publish_day, [(lake, day, shas, run_id) for day, shas in jobs], workers, **options)

"""Resample the lake's raw poses to the 1 Hz ``poses_1hz`` table, one day at a time (DESIGN §3).

For each day D of ``LAKE/poses`` (within the config's range) the raw records of
``[D - pad, D + 1 day + pad)`` are read (``pad = edge_pad_s``: the neighbouring days' edges, so a
segment crossing midnight is splined as one piece; the not-a-knot spline forgets a far-away end
within a few knots), robot chunk by robot chunk so that neither the month nor a whole day's
fleet need sit in memory. Each robot's records are de-duplicated, split into segments at gaps
longer than ``max_gap_s`` and resampled by :mod:`pincode.data.spline`; only samples inside D are
kept. A segment's ``segment_id`` is the epoch second of its first sample, carried across midnight
from the previous day's published partition, so one segment keeps one id on both days.

A day is validated (:class:`schemas.poses_1hz.Poses1Hz`), staged in a hidden ``.tmp-`` folder and
swapped in atomically with a ``_source.json`` sidecar holding the fingerprint of its inputs (the
raw files of D-1, D, D+1, the config, the previous day's output) and the SHA-256 of its output.
A day whose fingerprint is unchanged is skipped, so re-running is cheap and idempotent.

What a day takes from the day before is therefore small: the segment ids of the segments that
cross midnight (the previous partition's last sample per robot) and, in its fingerprint, the
previous partition's SHA-256. Everything else of a robot chunk (read, clean, spline, validate)
depends only on the raw files, which is what ``workers > 1`` runs in worker processes
(:mod:`pincode.data.resample_pool`). One day's work is :mod:`pincode.data.day_resampling`'s, whichever runs it:
this module drives the days in order, serially or through the pool, and sums up.
"""

from __future__ import annotations

import datetime as dt
import logging
import time
from collections.abc import Generator, Iterable
from contextlib import closing
from dataclasses import asdict, dataclass, field
from pathlib import Path

from pincode.core.errors import DataError
from pincode.core.progress import Progress
from pincode.core.workers import may_start_workers
from pincode.data.config import DatasetConfig
from pincode.data.day_resampling import SKIP_COUNTERS, DayCounts, day_fingerprint, is_unchanged, resample_day
from pincode.data.partitions import in_range, list_days
from pincode.lake.duck import connect

log = logging.getLogger("pincode.data")


@dataclass(frozen=True)
class ResampleSummary:
    """What :func:`resample_lake` did.

    Attributes:
        days_written: days (re)computed and published.
        days_unchanged: days whose inputs were unchanged (skipped).
        robots: distinct robots seen in the written days.
        input_rows: raw records read for the written days (own day only).
        output_rows: 1 Hz samples written.
        segments: segment pieces written (a segment crossing midnight counts once per day).
        derived_rows: samples whose ``v, omega`` were derived from the pose splines.
        skipped: counted anomalies (own-day records): dropped ``nonfinite_rows``,
            ``duplicate_timestamps`` (exact), ``near_duplicate_timestamps`` (within ``min_dt_s``),
            ``outlier_rows`` (position spikes); ``jump_splits`` (segments ended by a teleport);
            ``single_record_segments`` (a record with no neighbour within the gap limit, dropped).
        seconds: wall-clock time.
    """

    days_written: int = 0
    days_unchanged: int = 0
    robots: int = 0
    input_rows: int = 0
    output_rows: int = 0
    segments: int = 0
    derived_rows: int = 0
    skipped: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0

    def to_dict(self) -> dict:
        """Plain JSON-able dict."""
        return asdict(self)


def _serial_days(
    con, lake: Path, raw_days: dict[dt.date, list[Path]], todo: Iterable[dt.date], config: DatasetConfig
) -> Generator[tuple[dt.date, DayCounts | None], None, None]:
    """Each day of ``todo`` in order, resampled here: ``(day, counts)``, ``counts`` None when unchanged."""
    for day in todo:
        fingerprint = day_fingerprint(lake, raw_days, day, config)
        if is_unchanged(lake, day, fingerprint):
            yield day, None
        else:
            yield day, resample_day(con, lake, raw_days, day, config, fingerprint)


def resample_lake(lake: str | Path, config: DatasetConfig, progress: Progress | None = None) -> ResampleSummary:
    """Resample every raw day of ``LAKE/poses`` in the config's range to ``LAKE/poses_1hz``.

    Days are published in order (the segment carry flows forward); unchanged days are skipped.
    With ``config.workers`` > 1 the robot chunks of the days are resampled in that many worker
    processes (:mod:`pincode.data.resample_pool`) while this process carries the segment ids
    and writes: the partitions, their sidecars and the summary are those of the serial run
    (``workers = 1``), byte for byte; in a daemonic process (a Dask worker), which may not start
    processes, it runs serially with a warning. ``progress`` gets one update per day either way.

    Raises:
        DataError: the lake has no raw poses in the requested range.
    """
    started = time.monotonic()
    lake = Path(lake)
    raw_days = list_days(lake, "poses")
    todo = in_range(raw_days, *config.day_range)
    if not todo:
        where = (
            f" between {config.start or 'the start'} and {config.end or 'the end'}"
            if (config.start or config.end)
            else ""
        )
        raise DataError(f"lake {lake}: no raw poses under {lake / 'poses'}/date=*/{where}; ingest first")
    if progress is not None and progress.total is None:
        progress.total = len(todo)
    totals = DayCounts()
    written = unchanged = 0
    serial = config.workers == 1
    if not serial and not may_start_workers(config.workers, log, "resampling"):
        serial = True
    con = connect(threads=2)
    try:
        if serial:
            days = _serial_days(con, lake, raw_days, todo, config)
        else:
            from pincode.data.resample_pool import parallel_days

            days = parallel_days(con, lake, raw_days, list(todo), config)
        with closing(days):  # a failure here stops the worker processes before the connection closes
            for day, counts in days:
                if counts is None:
                    unchanged += 1
                else:
                    written += 1
                    totals.add(counts)
                if progress is not None:
                    progress.update(1, note=day.isoformat())
    finally:
        con.close()
    return ResampleSummary(
        days_written=written,
        days_unchanged=unchanged,
        robots=len(totals.robots),
        input_rows=totals.input_rows,
        output_rows=totals.output_rows,
        segments=totals.segments,
        derived_rows=totals.derived_rows,
        skipped={name: getattr(totals, name) for name in SKIP_COUNTERS},
        seconds=time.monotonic() - started,
    )

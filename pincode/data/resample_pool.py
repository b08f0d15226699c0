"""Resampling in worker processes: the robot chunks of many days at once, published as the serial run.

:func:`pincode.data.resample.resample_lake` with ``DatasetConfig.workers > 1`` runs
:func:`parallel_days`. What a day takes from the day before (module docstring of
:mod:`pincode.data.resample`) is split off, so that the costly part runs anywhere, in any order:

- **workers** (``spawn``ed processes, one DuckDB connection each) read, clean, spline and validate
  one 16-robot chunk of a day (:func:`pincode.data.day_resampling.resample_chunk`) with an empty carry:
  every segment gets its own id, and each piece reports the record times that bound its segment.
  Nothing there reads the previous day's output, so the chunks of day D+1 run while day D is
  still being written;
- **this process** takes the days in order, as the serial loop does: the fingerprint (with the
  previous day's SHA-256, now final) decides skip or write, the carry is read from the previous
  day's partition (:func:`pincode.data.day_resampling.previous_day_carry`), :func:`apply_carry` applies the serial
  rule to each piece (a piece whose segment holds the previous day's last sample takes that
  sample's id), and :func:`pincode.data.day_resampling.write_day` writes the chunks in robot order.

The tables reaching the Parquet writer are therefore the serial run's, column for column and chunk
for chunk (``segment_id`` is one int64 array either way; the schema has no rule on its values, so
validating before the carry is validating after it), and so are the bytes, the sidecars and the
counts. A day is sent to the workers ahead of its turn when its fingerprint, taken with the
previous day's current SHA-256, already differs from its sidecar's (new raw files around it, a new
config: it is all but certain to be written); otherwise it waits for the previous day. If the
exact check at its turn says "unchanged" after all (the previous day came back to the bytes it had
when this day was written), its chunks are dropped: workers never write, so nothing needs undoing.

Memory: each worker holds one chunk (~16 robot-days of records), and at most ``2 x workers`` chunk
results wait here to be written.
"""

from __future__ import annotations

import datetime as dt
import multiprocessing
import signal
from collections import deque
from collections.abc import Generator, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path

import duckdb
import pyarrow as pa

from pincode.data.config import DatasetConfig
from pincode.data.day_resampling import (
    ChunkResult,
    DayCounts,
    DaySpec,
    day_fingerprint,
    day_spec,
    is_unchanged,
    previous_day_carry,
    resample_chunk,
    write_day,
)
from pincode.lake.duck import connect
from pincode.schemas.poses_1hz import SCHEMA

_CON: duckdb.DuckDBPyConnection | None = None
"""The worker process's DuckDB connection (set by :func:`_init_worker`; None in the parent)."""


def _init_worker() -> None:
    """Worker start: Ctrl-C is the parent's to handle (it stops the pool); one DuckDB thread."""
    global _CON
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _CON = connect(threads=1)


def _run_chunk(spec: DaySpec, chunk: tuple[str, ...], config: DatasetConfig) -> ChunkResult:
    """In a worker: :func:`~pincode.data.day_resampling.resample_chunk` with no carry."""
    return resample_chunk(_CON, spec, chunk, config, carry={})


def apply_carry(result: ChunkResult, carry: dict[str, tuple[int, int]]) -> ChunkResult:
    """``result`` (resampled with no carry) with the segment ids the serial run gives it.

    The rule of :func:`pincode.data.day_resampling._resample_robot`: a piece of robot ``r`` whose segment's
    records span ``[first_us, last_us]`` with ``first_us <= carry[r][0] <= last_us`` (the previous
    day's last sample of ``r``) takes ``carry[r][1]`` as its ``segment_id``.

    Args:
        result: a chunk from :func:`_run_chunk`.
        carry: robot -> (last sample epoch-us, segment_id) of the previous day's partition.
    """
    hits = [
        (row, rows, carry[name][1])
        for name, row, rows, first_us, last_us in result.pieces
        if name in carry and first_us <= carry[name][0] <= last_us
    ]
    if not hits:
        return result
    column = result.table.schema.get_field_index("segment_id")
    ids = result.table.column(column).to_numpy().copy()
    for row, rows, segment_id in hits:
        ids[row : row + rows] = segment_id
    table = result.table.set_column(column, SCHEMA.field("segment_id"), pa.array(ids, pa.int64()))
    return ChunkResult(table, result.counts, result.pieces)


class _Schedule:
    """The days of one parallel run: which are submitted, decided and written (see the module docstring)."""

    def __init__(
        self,
        con,
        lake: Path,
        raw_days: dict[dt.date, list[Path]],
        days: list[dt.date],
        config: DatasetConfig,
        pool: ProcessPoolExecutor,
    ) -> None:
        self.con, self.lake, self.raw_days, self.days, self.config, self.pool = con, lake, raw_days, days, config, pool
        self.index = {day: i for i, day in enumerate(days)}
        self.window = 2 * config.workers
        self.written_through = -1
        """Index in ``days`` of the last day this process has finished (written or skipped)."""
        self.decided: dict[dt.date, bool] = {}
        """Exact decisions (True: write), taken once the previous day is final."""
        self.dropped: set[dt.date] = set()
        self.specs: dict[dt.date, DaySpec] = {}
        self.queued: deque[tuple[dt.date, Future]] = deque()
        self._jobs = self._job_stream()
        self._exhausted = False

    def _previous_final(self, i: int) -> bool:
        """Whether the partition before ``days[i]`` (the calendar day before) will not change any more."""
        j = self.index.get(self.days[i] - dt.timedelta(days=1))
        return j is None or j <= self.written_through or self.decided.get(self.days[j]) is False

    def decide(self, i: int) -> bool | None:
        """Write ``days[i]``? Exact (and remembered) once the previous day is final; before that True
        (send it ahead) when it is dirty with the previous day's current SHA-256, else None (wait)."""
        day = self.days[i]
        if day in self.decided:
            return self.decided[day]
        dirty = not is_unchanged(self.lake, day, day_fingerprint(self.lake, self.raw_days, day, self.config))
        if self._previous_final(i):
            self.decided[day] = dirty
            return dirty
        return True if dirty else None

    def _job_stream(self) -> Iterator[tuple[dt.date, tuple[str, ...]] | None]:
        """The chunks to submit, in day and robot order; ``None``: nothing until a day is finished."""
        for i, day in enumerate(self.days):
            while (write := self.decide(i)) is None:
                yield None
            if not write:
                continue
            self.specs[day] = day_spec(self.con, self.raw_days, day, self.config)
            for chunk in self.specs[day].chunks():
                if day in self.dropped:
                    break
                yield day, chunk

    def top_up(self) -> None:
        """Submit chunks until ``window`` are in flight or none may be submitted yet."""
        while not self._exhausted and len(self.queued) < self.window:
            try:
                job = next(self._jobs)
            except StopIteration:
                self._exhausted = True
                break
            if job is None:
                return
            day, chunk = job
            self.queued.append((day, self.pool.submit(_run_chunk, self.specs[day], chunk, self.config)))

    def results(self, day: dt.date, carry: dict[str, tuple[int, int]]) -> Iterator[ChunkResult]:
        """The chunks of ``day`` in order, carried; more chunks are submitted as each arrives."""
        self.top_up()
        if day not in self.specs:
            raise RuntimeError(f"internal: resample day {day} was not planned")  # the job stream waits at it
        for _ in self.specs[day].chunks():
            if not self.queued:
                self.top_up()
            queued_day, future = self.queued.popleft()
            if queued_day != day:
                raise RuntimeError(f"internal: resample chunk of {queued_day} arrived while writing {day}")
            self.top_up()
            yield apply_carry(future.result(), carry)

    def drop(self, day: dt.date) -> None:
        """Forget the chunks of ``day`` (decided unchanged after it was sent ahead)."""
        self.dropped.add(day)
        while self.queued and self.queued[0][0] == day:
            self.queued.popleft()[1].cancel()


def parallel_days(
    con, lake: Path, raw_days: dict[dt.date, list[Path]], days: list[dt.date], config: DatasetConfig
) -> Generator[tuple[dt.date, DayCounts | None], None, None]:
    """Each day of ``days`` (in order) resampled with ``config.workers`` worker processes and written
    here: ``(day, counts)``, ``counts`` None when the day was unchanged (skipped).

    ``con`` is this process's DuckDB connection (robots of a day, the carry). Closing the generator
    (or an error) cancels what is queued and waits for the running chunks before returning.
    """
    pool = ProcessPoolExecutor(
        config.workers, mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker
    )
    try:
        schedule = _Schedule(con, lake, raw_days, days, config, pool)
        schedule.top_up()
        for i, day in enumerate(days):
            if not schedule.decide(i):
                schedule.drop(day)
                schedule.written_through = i
                yield day, None
                continue
            fingerprint = day_fingerprint(lake, raw_days, day, config)
            carry = previous_day_carry(con, lake, day)
            counts = write_day(lake, day, fingerprint, schedule.results(day, carry))
            schedule.written_through = i
            yield day, counts
    finally:
        pool.shutdown(wait=True, cancel_futures=True)

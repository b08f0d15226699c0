"""``ingest``: pose-log files in (docs/input-format.md), the lake of docs/lake.md out (``pincode ingest``).

One run, in visible phases:

1. *recover*: remove what a crashed run left (``LAKE/.staging``, fragments no catalog row owns);
2. *plan*: hash every source file (SHA-256). A ``(path, hash)`` already in the catalog is a no-op;
   a hash already ingested under another path is recorded as a ``duplicate`` (no rows); a known
   path with new content *supersedes* its old version (that version's days are re-published);
3. *land* each new file (:func:`pincode.lake.land.land_file`): chunked read, typing, pandera row
   rules, rows written per day into staging; with ``IngestConfig.workers > 1``, several files at
   once in worker processes (:mod:`pincode.lake.land_pool`), taken back here in plan order;
4. *gate*: dbt-style thresholds (``IngestConfig.*_warn_fraction`` / ``*_error_fraction``) on the
   quarantined-row and rejected-file fractions of this run's new files; above an error fraction the
   run fails with :class:`~pincode.core.errors.DataError` and the lake is left exactly as it was;
5. *commit*: fragments move into ``LAKE/landed``, then one catalog transaction records the files,
   their days, and marks those days dirty;
6. *publish* every dirty day (:func:`pincode.lake.publish.publish_day`: staging, verify, atomic
   swap), each followed by one catalog transaction (partition, per-file counts, day clean); with
   ``IngestConfig.workers > 1``, several days at once in worker processes
   (:mod:`pincode.lake.publish_pool`), recorded here in day order (the same bytes and catalog);
7. *views*: the ``sql/views_*.sql`` views are (re)created inside ``catalog.duckdb`` too, for
   whoever opens that file while no ingest runs (``pincode sql`` does not: it never blocks).

A crash at any point leaves every published day readable (old or new) and the next run converges:
uncommitted landings are redone, dirty days are re-published (byte-identical output). Memory is
bounded by a chunk while landing and by one day while publishing.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import logging
import os
import shutil
import time
import uuid
from collections import Counter, defaultdict
from contextlib import closing
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from pincode.core.atomic import TMP_PREFIX, write_bytes_atomic
from pincode.core.checksums import sha256_file
from pincode.core.errors import DataError
from pincode.core.faults import fault_point
from pincode.core.progress import Progress
from pincode.core.sqlfiles import load_sql
from pincode.core.workers import may_start_workers
from pincode.lake import catalog, layout
from pincode.lake.config import IngestConfig
from pincode.lake.land import Landed, land_file, undated_quarantine
from pincode.lake.publish import DayResult, publish_day
from pincode.lake.sources import SourceFile, discover, overlaps
from pincode.lake.views import create_view, view_names

log = logging.getLogger("pincode.lake")
UTC = dt.timezone.utc
LIVE = ("landed", "ingested")


@dataclasses.dataclass(frozen=True)
class IngestSummary:
    """What one ingest run did. Row counts cover the file versions this run recorded."""

    run_id: str
    lake: str
    files_seen: int
    """Source files in the run's range."""
    files_new: int
    """New file versions landed (including rejected ones)."""
    files_unchanged: int
    """Already ingested with the same content: no-ops."""
    files_duplicate: int
    """Same content as another file already ingested (SHA-256): recorded, no rows."""
    files_changed: int
    """Known paths with new content (their old version was superseded)."""
    files_quarantined: int
    """Files rejected whole."""
    rows_in: int
    rows_kept: int
    rows_duplicate: int
    """Copies dropped because another copy of their key was kept (``duplicate_exact`` and
    ``duplicate_merged``): ``rows_in = rows_kept + rows_duplicate + rows_quarantined``."""
    rows_quarantined: int
    quarantined_by_rule: dict[str, int]
    """Row rules -> rows, file rules -> files."""
    days_published: tuple[str, ...]
    days_removed: tuple[str, ...]
    warnings: tuple[str, ...]
    seconds: dict[str, float]
    """Wall time per phase: hash, read, validate, land, publish, total."""
    rows_merged: int = 0
    """Of ``rows_duplicate``: copies that differed from the kept row only where one had a null, and
    whose values were merged into it (``duplicate_merged``)."""

    def to_dict(self) -> dict:
        """JSON-able form."""
        return dataclasses.asdict(self)

    def lines(self) -> list[str]:
        """The end-of-run summary, one fact per line."""
        out = [
            f"run {self.run_id}: {self.files_seen} files seen, {self.files_new} new, {self.files_unchanged} unchanged, "
            f"{self.files_duplicate} duplicate content, {self.files_changed} changed, "
            f"{self.files_quarantined} quarantined",
            f"rows: {self.rows_in} in, {self.rows_kept} kept, {self.rows_duplicate} duplicates dropped"
            + (f" ({self.rows_merged} of them merged into the kept row)" if self.rows_merged else "")
            + f", {self.rows_quarantined} quarantined",
            f"days published: {len(self.days_published)}"
            + (f" ({self.days_published[0]} .. {self.days_published[-1]})" if self.days_published else "")
            + (f"; removed: {', '.join(self.days_removed)}" if self.days_removed else ""),
        ]
        if self.quarantined_by_rule:
            out.append(
                "quarantined by rule: " + ", ".join(f"{k} {v}" for k, v in sorted(self.quarantined_by_rule.items()))
            )
        out.extend(f"warning: {w}" for w in self.warnings)
        return out


def _as_date(value: str | dt.date | None, name: str) -> dt.date | None:
    if value is None or isinstance(value, dt.date):
        return value
    try:
        return dt.date.fromisoformat(str(value))
    except ValueError as exc:
        raise DataError(f"{name}: expected a date YYYY-MM-DD, got {value!r}") from exc


def run_range(start: dt.date | None, end: dt.date | None) -> tuple[dt.datetime | None, dt.datetime | None]:
    """Inclusive dates to a UTC ``[start, end)`` datetime range."""
    lo = dt.datetime.combine(start, dt.time(), UTC) if start else None
    hi = dt.datetime.combine(end + dt.timedelta(days=1), dt.time(), UTC) if end else None
    return lo, hi


def new_run_id(now: dt.datetime, previous: str | None = None) -> str:
    """``YYYYMMDDTHHMMSS.ffffffZ-xxxxxx``, sorting after ``previous`` (the latest run id) even if the
    clock went back: the publish step keeps the copy of a row from the earliest run, by this order."""
    stamp = now
    if previous:
        try:
            last = dt.datetime.strptime(previous.split("-")[0], "%Y%m%dT%H%M%S.%fZ").replace(tzinfo=UTC)
        except ValueError:
            last = None
        if last is not None and stamp <= last:
            stamp = last + dt.timedelta(microseconds=1)
    return stamp.strftime("%Y%m%dT%H%M%S.%fZ") + "-" + uuid.uuid4().hex[:6]


def recover(lake: Path, con) -> None:
    """Remove staging and ``.tmp-*`` leftovers of a crashed run, and landed files no live catalog row owns."""
    shutil.rmtree(layout.staging_root(lake), ignore_errors=True)
    records = catalog.file_records(con)
    live = {r.sha256 for r in records if r.status in LIVE}
    owned = live | {r.sha256 for r in records if r.status == "quarantined"}
    for path in (lake / layout.LANDED).glob(f"{layout.DAY_GLOB}/*.parquet"):
        if path.stem not in live:
            path.unlink()
    for path in (lake / layout.QUARANTINE / layout.UNDATED).glob("part-*.parquet"):
        if path.stem.removeprefix("part-") not in owned:
            path.unlink()
    for table in (layout.POSES, layout.QUARANTINE):  # a killed atomic write or rename-aside leaves .tmp-*
        for path in [*(lake / table).glob(f"{TMP_PREFIX}*"), *(lake / table).glob(f"*/{TMP_PREFIX}*")]:
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)


def _remove_if_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass


def ingest(
    source: str | Path,
    lake: str | Path,
    config: IngestConfig,
    start: str | dt.date | None = None,
    end: str | dt.date | None = None,
    progress: Progress | None = None,
) -> IngestSummary:
    """Ingest the pose logs of ``source`` into ``lake`` (see the module docstring for the phases).

    Args:
        source: a folder (searched recursively), a file, or a glob of ``.parquet``/``.csv``/``.csv.gz``.
        lake: the lake root (created if absent).
        config: rules and thresholds.
        start, end: inclusive UTC dates; files whose name declares a range outside them are not read,
            and files without a date in their name must hold rows in that range.
        progress: receives one update per landed file and per published day (its ``total`` is set
            to files + days when None), with rows so far in the note.

    Raises:
        DataError: no source files, another ingest holds the lake, or an error threshold is exceeded
            (then nothing is published and the catalog records the failed run).
    """
    t_total = time.perf_counter()
    lake = Path(lake).resolve()
    start_d, end_d = _as_date(start, "--from"), _as_date(end, "--to")
    if start_d and end_d and start_d > end_d:
        raise DataError(f"--from {start_d} is after --to {end_d}")
    lo, hi = run_range(start_d, end_d)
    files = [f for f in discover(source) if overlaps(f.declared, lo, hi)]
    if not files:
        log.warning("%s: no pose-log files (.parquet, .csv, .csv.gz) in the requested range", source)
    now = dt.datetime.now(UTC)
    lake.mkdir(parents=True, exist_ok=True)
    con = catalog.open_catalog(lake)
    run_id = new_run_id(now, catalog.last_run_id(con))
    seconds: defaultdict[str, float] = defaultdict(float)  # phase -> seconds
    try:
        con.execute(
            load_sql("catalog_insert_run"),
            {"run_id": run_id, "started_at": now, "source": str(source), "range_start": start_d, "range_end": end_d},
        )
        recover(lake, con)
        fault_point("lake.ingest.recovered")
        plan = _plan(con, files, seconds)
        fault_point("lake.ingest.planned")
        staging = layout.staging_root(lake) / f"run-{run_id}"
        if progress is not None and progress.total is None:
            progress.total = len(plan.new)
        landed = _land_new(plan.new, config, run_id, staging, (lo, hi), now, seconds, progress)
        warnings = _gate(landed, config) + [f"{x.src.path.name}: {w}" for x in landed for w in x.warnings]
        _commit(lake, con, plan, landed, run_id, now)
        fault_point("lake.ingest.committed")
        shutil.rmtree(staging, ignore_errors=True)
        if progress is not None and progress.total is not None:
            progress.total += len(catalog.dirty_days(con))
        t_pub = time.perf_counter()
        results = _publish_dirty(lake, con, run_id, config, progress)
        seconds["publish"] += time.perf_counter() - t_pub
        _remove_if_empty(layout.staging_root(lake))
        fault_point("lake.ingest.published")
        con.execute(load_sql("catalog_update_file_counts"))
        con.execute(load_sql("catalog_mark_ingested"))
        fault_point("lake.ingest.marked")
        for name in view_names():  # docs/lake.md: the catalog also carries the views, for readers of the file
            try:
                create_view(con, name, lake)
            except DataError as exc:  # a broken view file must not fail an ingest that has published
                log.warning("catalog view %s not created: %s", name, exc)
        summary = _summary(con, run_id, lake, files, plan, landed, results, warnings, seconds, t_total)
        fault_point("lake.ingest.before_finish")
        con.execute(
            load_sql("catalog_finish_run"),
            {
                "run_id": run_id,
                "finished_at": dt.datetime.now(UTC),
                "status": "succeeded",
                "message": None,
                "files_seen": summary.files_seen,
                "files_new": summary.files_new,
                "days_published": len(summary.days_published),
                "rows_in": summary.rows_in,
                "rows_kept": summary.rows_kept,
                "rows_quarantined": summary.rows_quarantined,
            },
        )
        if progress is not None:
            progress.close(note=f"{summary.rows_kept} rows kept, {len(summary.days_published)} days published")
        return summary
    except BaseException as exc:
        shutil.rmtree(layout.staging_root(lake), ignore_errors=True)
        try:
            recover(lake, con)  # what this run wrote without a committed catalog row goes (undated quarantine)
        except Exception:  # the catalog itself may be what failed; the next run's recover retries
            pass
        try:
            con.execute(
                load_sql("catalog_finish_run"),
                {
                    "run_id": run_id,
                    "finished_at": dt.datetime.now(UTC),
                    "status": "failed",
                    "message": str(exc)[:2000],
                    "files_seen": len(files),
                    "files_new": None,
                    "days_published": None,
                    "rows_in": None,
                    "rows_kept": None,
                    "rows_quarantined": None,
                },
            )
        except Exception:  # the catalog itself may be what failed; the original error matters
            pass
        raise
    finally:
        con.close()


@dataclasses.dataclass
class _Plan:
    new: list[tuple[SourceFile, str]]
    unchanged: int
    duplicates: list[tuple[SourceFile, str, str]]
    """``(file, sha256, path it duplicates)``."""
    superseded: list[tuple[str, str, str]]
    """``(path, old sha256, new sha256)``."""


def _plan(con, files: list[SourceFile], seconds: defaultdict[str, float]) -> _Plan:
    records = catalog.file_records(con)
    known = {(r.path, r.sha256) for r in records}
    holder = {r.sha256: r.path for r in records if r.status in LIVE + ("quarantined",)}
    live_by_path: dict[str, list[str]] = {}
    for r in records:
        if r.status in LIVE + ("quarantined",):
            live_by_path.setdefault(r.path, []).append(r.sha256)
    plan = _Plan(new=[], unchanged=0, duplicates=[], superseded=[])
    t0 = time.perf_counter()
    for src in files:
        sha = sha256_file(src.path)
        path = str(src.path)
        if (path, sha) in known:
            plan.unchanged += 1
            log.debug("%s: unchanged (SHA-256 %s), skipped", path, sha[:12])
            continue
        if sha in holder:
            plan.duplicates.append((src, sha, holder[sha]))
            log.warning(
                "%s: same content as %s (SHA-256 %s); recorded as a duplicate, no rows", path, holder[sha], sha[:12]
            )
            known.add((path, sha))
            continue
        for old in live_by_path.get(path, []):
            plan.superseded.append((path, old, sha))
            log.warning(
                "%s: content changed (SHA-256 %s -> %s); its days will be re-published", path, old[:12], sha[:12]
            )
        plan.new.append((src, sha))
        holder[sha] = path
        known.add((path, sha))
    seconds["hash"] += time.perf_counter() - t0
    return plan


def _land_new(
    jobs: list[tuple[SourceFile, str]],
    config: IngestConfig,
    run_id: str,
    staging: Path,
    run_range: tuple[dt.datetime | None, dt.datetime | None],
    now: dt.datetime,
    seconds: defaultdict[str, float],
    progress: Progress | None,
) -> list[Landed]:
    """Land every new file into ``staging / sha``, in plan order, each logged and counted as it comes back.

    With ``config.workers > 1`` and several files, the files are landed in worker processes
    (:func:`pincode.lake.land_pool.land_files`; in a daemonic process, which may not start processes,
    here, with a warning). The phase seconds are summed over files (with workers: more than the wall time).
    """
    landed: list[Landed] = []

    def take(item: Landed) -> None:
        _log_landed(item)
        fault_point("lake.ingest.landed")
        for phase, value in item.seconds.items():
            seconds[phase] += value
        landed.append(item)
        if progress is not None:
            progress.update(1, note=f"{sum(x.rows_in for x in landed)} rows")

    if config.workers > 1 and len(jobs) > 1 and may_start_workers(config.workers, log, "landing"):
        from pincode.lake.land_pool import land_files

        # closing() stops the workers (cancels what has not started, waits for the rest)
        with closing(land_files(jobs, config, run_id, staging, run_range, now, config.workers)) as results:
            for item in results:  # an error here stops the workers before the caller removes staging
                take(item)
        return landed
    for src, sha in jobs:
        take(land_file(src, sha, config, run_id, staging / sha, run_range, now))
    return landed


def _log_landed(item: Landed) -> None:
    path = item.src.path
    if item.rejected:
        log.warning("%s: quarantined whole file: %s: %s", path, *item.rejected)
        return
    if item.extra_columns:
        log.warning("%s: ignoring extra column(s) %s", path, ", ".join(item.extra_columns))
    for text in item.warnings:
        log.warning("%s: %s", path, text)
    if item.rules:
        rules = ", ".join(f"{k} {v}" for k, v in sorted(item.rules.items()))
        log.warning("%s: %d rows, %d quarantined by row rules (%s)", path, item.rows_in, item.rows_quarantined, rules)
    else:
        log.info("%s: %d rows, all passed the row rules", path, item.rows_in)


def _gate(landed: list[Landed], config: IngestConfig) -> list[str]:
    """Apply the warn/error thresholds; raise :class:`DataError` above an error fraction."""
    warnings: list[str] = []
    if not landed:
        return warnings
    rows_in = sum(x.rows_in for x in landed)
    rows_bad = sum(x.rows_quarantined for x in landed)
    rejected = [x for x in landed if x.rejected]
    row_fraction = rows_bad / rows_in if rows_in else 0.0
    file_fraction = len(rejected) / len(landed)
    rules: Counter[str] = Counter()
    for x in landed:
        if not x.rejected:
            rules.update(x.rules)
    top = ", ".join(f"{k} {v}" for k, v in rules.most_common(5))
    files_text = "; ".join(
        f"{x.src.path.name}: {x.rejected[0]} ({x.rejected[1][:160]})" for x in rejected[:5] if x.rejected
    )
    if row_fraction > config.quarantine_error_fraction:
        raise DataError(
            f"ingest failed: {rows_bad} of {rows_in} rows ({row_fraction:.2%}) broke row rules, above "
            f"quarantine_error_fraction {config.quarantine_error_fraction:.2%} ({top}); nothing was published"
        )
    if file_fraction > config.file_error_fraction:
        raise DataError(
            f"ingest failed: {len(rejected)} of {len(landed)} new files ({file_fraction:.2%}) were rejected, "
            f"above file_error_fraction {config.file_error_fraction:.2%} ({files_text}); nothing was published"
        )
    if row_fraction > config.quarantine_warn_fraction:
        warnings.append(
            f"{rows_bad} of {rows_in} rows ({row_fraction:.2%}) quarantined, above "
            f"quarantine_warn_fraction {config.quarantine_warn_fraction:.2%} ({top})"
        )
    if file_fraction > config.file_warn_fraction:
        warnings.append(f"{len(rejected)} of {len(landed)} new files rejected whole ({files_text})")
    for w in warnings:
        log.warning(w)
    return warnings


def _commit(lake: Path, con, plan: _Plan, landed: list[Landed], run_id: str, now: dt.datetime) -> None:
    """Move the run's fragments into ``LAKE/landed`` and record them (one catalog transaction)."""
    for item in landed:
        for day in item.day_rows:
            target = layout.landed_fragment(lake, day, item.sha256)
            target.parent.mkdir(parents=True, exist_ok=True)
            fault_point("lake.commit.move_fragment")
            os.replace(item.folder / f"{layout.day_name(day)}.parquet", target)
        undated = item.folder / "undated.parquet"
        if undated.exists():
            table = undated_quarantine(pq.read_table(undated))
            target = layout.undated_quarantine(lake, item.sha256)
            target.parent.mkdir(parents=True, exist_ok=True)
            sink = pa.BufferOutputStream()
            pq.write_table(table, sink, compression="zstd")
            write_bytes_atomic(target, sink.getvalue().to_pybytes())
    dirty: set[dt.date] = set()
    rejected = {item.sha256 for item in landed if item.rejected}
    for path, old, new in plan.superseded:
        if new in rejected:
            log.warning("%s: the new content is rejected; the previous version %s stays in the lake", path, old[:12])
    plan.superseded = [entry for entry in plan.superseded if entry[2] not in rejected]
    fault_point("lake.commit.before_catalog")
    with catalog.transaction(con):
        for path, old, new in plan.superseded:
            dirty.update(catalog.days_of(con, old))
            con.execute(
                load_sql("catalog_supersede_file"),
                {"path": path, "sha256": old, "reason": f"replaced by content {new[:12]}"},
            )
            con.execute(load_sql("catalog_delete_file_days"), {"sha256": old})
        for item in landed:
            notes = [f"ignored extra column(s) {', '.join(item.extra_columns)}"] if item.extra_columns else []
            warnings = "; ".join([*notes, *item.warnings]) or None
            status, reason = (
                ("quarantined", f"{item.rejected[0]}: {item.rejected[1]}") if item.rejected else ("landed", None)
            )
            con.execute(
                load_sql("catalog_insert_file"),
                {
                    "path": str(item.src.path),
                    "sha256": item.sha256,
                    "size_bytes": item.src.size_bytes,
                    "status": status,
                    "reason": reason,
                    "warnings": warnings,
                    "rows_in": item.rows_in,
                    "rows_quarantined": item.undated_rows if not item.rejected else 0,
                    "first_ts": item.first_ts,
                    "last_ts": item.last_ts,
                    "run_id": run_id,
                    "ingested_at": now,
                },
            )
            for day, rows in sorted(item.day_rows.items()):
                con.execute(
                    load_sql("catalog_insert_file_day"),
                    {
                        "sha256": item.sha256,
                        "date": day,
                        "rows_in": rows,
                        "rows_kept": None,
                        "rows_duplicate": None,
                        "rows_quarantined": None,
                    },
                )
                dirty.add(day)
            if item.undated_rows and not item.rejected:
                con.execute(
                    load_sql("catalog_insert_file_day"),
                    {
                        "sha256": item.sha256,
                        "date": None,
                        "rows_in": item.undated_rows,
                        "rows_kept": 0,
                        "rows_duplicate": 0,
                        "rows_quarantined": item.undated_rows,
                    },
                )
        for src, sha, original in plan.duplicates:
            con.execute(
                load_sql("catalog_insert_file"),
                {
                    "path": str(src.path),
                    "sha256": sha,
                    "size_bytes": src.size_bytes,
                    "status": "duplicate",
                    "reason": f"same content (SHA-256) as {original}",
                    "warnings": None,
                    "rows_in": 0,
                    "rows_quarantined": 0,
                    "first_ts": None,
                    "last_ts": None,
                    "run_id": run_id,
                    "ingested_at": now,
                },
            )
        for day in sorted(dirty):
            con.execute(load_sql("catalog_mark_dirty"), {"date": day})
    fault_point("lake.commit.after_catalog")
    for _, old, _ in plan.superseded:
        for fragment in (lake / layout.LANDED).glob(f"{layout.DAY_GLOB}/{old}.parquet"):
            fragment.unlink()
        layout.undated_quarantine(lake, old).unlink(missing_ok=True)


def _publish_dirty(lake: Path, con, run_id: str, config: IngestConfig, progress: Progress | None) -> list[DayResult]:
    """Publish every dirty day, each recorded in the catalog in one transaction right after its swap.

    With ``config.workers > 1`` and several dirty days, the days are published in worker processes
    (:func:`pincode.lake.publish_pool.publish_days`) and recorded here in day order as each is done
    (in a daemonic process, which may not start processes, here, with a warning).
    """
    options = {
        "row_group_rows": config.row_group_rows,
        "threads": config.threads,
        "memory_mb": config.publish_memory_mb,
        "memory_sort_rows": config.memory_sort_rows,
    }
    days = catalog.dirty_days(con)
    results = []
    if config.workers > 1 and len(days) > 1 and may_start_workers(config.workers, log, "publishing"):
        from pincode.lake.publish_pool import publish_days

        jobs = [(day, catalog.live_fragments(con, day)) for day in days]
        # closing() stops the workers (cancels what has not started, waits for the rest)
        with closing(publish_days(lake, jobs, run_id, config.workers, **options)) as published:
            for result in published:  # an error here stops the workers before the caller cleans up
                fault_point("lake.publish.before_catalog")
                results.append(_record(con, result, run_id, progress))
        return results
    for day in days:
        shas = catalog.live_fragments(con, day)
        result = publish_day(lake, day, shas, run_id, **options)
        fault_point("lake.publish.before_catalog")
        results.append(_record(con, result, run_id, progress))
    return results


def _record(con, result: DayResult, run_id: str, progress: Progress | None) -> DayResult:
    """One catalog transaction for a published day: per-file counts, the partition, the day clean."""
    day = result.day
    with catalog.transaction(con):
        for sha, rows_in, kept, dup, quar, _merged in result.counts:
            con.execute(
                load_sql("catalog_set_day_counts"),
                {
                    "sha256": sha,
                    "date": day,
                    "rows_in": rows_in,
                    "rows_kept": kept,
                    "rows_duplicate": dup,
                    "rows_quarantined": quar,
                },
            )
        if result.rows:
            con.execute(
                load_sql("catalog_upsert_partition"),
                {
                    "date": day,
                    "rows": result.rows,
                    "robots": result.robots,
                    "rows_quarantined": result.rows_quarantined,
                    "rows_duplicate": result.rows_duplicate,
                    "bytes": result.bytes,
                    "content_sha256": result.content_sha256,
                    "files": len(result.counts),
                    "run_id": run_id,
                    "published_at": dt.datetime.now(UTC),
                },
            )
        else:
            con.execute(load_sql("catalog_delete_partition"), {"date": day})
        con.execute(load_sql("catalog_clean_day"), {"date": day})
    fault_point("lake.publish.recorded")
    log.info(
        "published %s: %d rows, %d robots, %d duplicates dropped (%d merged), %d quarantined",
        day,
        result.rows,
        result.robots,
        result.rows_duplicate,
        result.rows_merged,
        result.rows_quarantined,
    )
    if progress is not None:
        progress.update(1, note=f"published {day}: {result.rows} rows")
    return result


def _summary(
    con,
    run_id: str,
    lake: Path,
    files: list[SourceFile],
    plan: _Plan,
    landed: list[Landed],
    results: list[DayResult],
    warnings: list[str],
    seconds: defaultdict[str, float],
    t_total: float,
) -> IngestSummary:
    _, rows_in, kept, dup, quar = con.execute(load_sql("catalog_run_totals"), {"run_id": run_id}).fetchall()[0]
    by_rule: Counter[str] = Counter()
    for item in landed:
        by_rule.update(item.rules)
    for result in results:
        if "conflicting_duplicate" in result.quarantined_by_rule:
            by_rule["conflicting_duplicate"] += result.quarantined_by_rule["conflicting_duplicate"]
    ours = {item.sha256 for item in landed}  # the file versions the run totals above cover
    merged = sum(c[5] for result in results for c in result.counts if c[0] in ours)
    seconds["total"] = time.perf_counter() - t_total
    return IngestSummary(
        run_id=run_id,
        lake=str(lake),
        files_seen=len(files),
        files_new=len(plan.new),
        files_unchanged=plan.unchanged,
        files_duplicate=len(plan.duplicates),
        files_changed=len({p for p, _, _ in plan.superseded}),
        files_quarantined=sum(1 for x in landed if x.rejected),
        rows_in=int(rows_in),
        rows_kept=int(kept),
        rows_duplicate=int(dup),
        rows_merged=int(merged),
        rows_quarantined=int(quar),
        quarantined_by_rule=dict(sorted(by_rule.items())),
        days_published=tuple(r.day.isoformat() for r in results if not r.removed and r.rows),
        days_removed=tuple(r.day.isoformat() for r in results if r.removed or not r.rows),
        warnings=tuple(warnings),
        seconds={k: round(v, 3) for k, v in seconds.items()},
    )

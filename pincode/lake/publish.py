"""Publishing one day: classify its landed rows, stage the partition, verify it, swap it in.

The steps, for day ``D`` (docs/lake.md):

1. *classify* the landed rows of ``D`` from all live file versions: keys held by more than one
   valid row are found with a hash aggregate (``sql/publish_dup_keys.sql``) and only those rows
   are ranked (``sql/publish_dup_rows.sql``): the earliest ingested copy is kept, agreeing copies
   are dropped and counted (``duplicate_exact``), copies that differ only where one has a null
   (an odometry sample missing from one delivery) are merged into the kept row, which takes the
   non-null value of each column, and dropped and counted (``duplicate_merged``); a key whose
   copies disagree on a non-null value is quarantined whole (``conflicting_duplicate``); row-rule
   failures stay quarantined;
2. *stage* ``poses/date=D/part-0.parquet`` under ``LAKE/.staging``: the kept rows are sorted by
   ``robot_id, ts`` in Arrow/numpy (:func:`sort_day`; a day of up to ``memory_sort_rows`` rows,
   several times faster than DuckDB's sort of the strings), or for a larger day by DuckDB
   (capped at ``memory_mb``, spilling beyond it), and written one row group at a time, each
   checked against ``schemas.poses.Poses`` and the sort order across groups before it is written;
   the day's quarantine is checked against ``schemas.quarantine.Quarantine`` and staged beside it;
3. *verify* the staged files read back from disk: schema and row count against the per-file
   accounting;
4. *swap* each staged folder into place with :func:`pincode.core.atomic.replace_dir_atomic` (an
   atomic exchange: readers see the old day or the new one, never a mix or a gap);
5. the caller records the partition and the per-file counts in the catalog in one transaction.

The output depends only on the set of landed fragments, so re-publishing a day is byte-for-byte
idempotent, and a crash anywhere before step 5 is repaired by publishing again.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import logging
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path

import duckdb
import numpy as np
import pandera.errors
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from pincode.core.atomic import remove_dir_atomic, replace_dir_atomic
from pincode.core.channels import SERIES
from pincode.core.checksums import sha256_file
from pincode.core.errors import DataError
from pincode.core.faults import fault_point
from pincode.core.sqlfiles import load_sql, sql_string_literal
from pincode.lake import layout
from pincode.lake.duck import connect
from pincode.schemas.poses import SCHEMA as POSES_SCHEMA
from pincode.schemas.poses import Poses
from pincode.schemas.quarantine import SCHEMA as QUARANTINE_SCHEMA
from pincode.schemas.quarantine import Quarantine


@dataclasses.dataclass(frozen=True)
class DayResult:
    """What publishing one day wrote."""

    day: dt.date
    rows: int
    """Rows in the published poses partition."""
    robots: int
    rows_quarantined: int
    rows_duplicate: int
    """Copies dropped because another copy of their key was kept: exact and merged copies."""
    rows_conflicting: int
    bytes: int
    content_sha256: str
    counts: tuple[tuple[str, int, int, int, int, int], ...]
    """Per source file version: ``(sha256, rows_in, rows_kept, rows_duplicate, rows_quarantined,
    rows_merged)``, with ``rows_in = rows_kept + rows_duplicate + rows_quarantined``."""
    quarantined_by_rule: dict[str, int]
    removed: bool = False
    """True when the day has no rows left and its partitions were removed."""
    rows_merged: int = 0
    """Of ``rows_duplicate``: copies that differed from the kept row only by nulls and were merged
    into it (``duplicate_merged``)."""


log = logging.getLogger("pincode.lake")


def before_swap(day: dt.date, staged: Path) -> None:
    """Hook between verification and the swap (tests inject crashes here); a fault point."""
    fault_point("lake.publish.before_swap")


def _write(table: pa.Table, path: Path, row_group_rows: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="zstd", row_group_size=row_group_rows, write_statistics=True)


def _verify(path: Path, schema: pa.Schema, rows: int) -> None:
    meta = pq.read_metadata(path)
    if meta.num_rows != rows:
        raise DataError(f"staged partition {path}: {meta.num_rows} rows on disk, {rows} expected")
    if not pq.read_schema(path).remove_metadata().equals(schema):
        raise DataError(f"staged partition {path}: schema on disk differs from the contract")


def _check(table: pa.Table, path: Path, rows_before: int, last: tuple | None) -> tuple:
    """Validate one row group of a staged poses file; returns its last key."""
    try:
        Poses.validate(table)
    except pandera.errors.SchemaError as exc:
        raise DataError(f"staged partition {path}: {exc}") from exc
    first = (table["robot_id"][0].as_py(), table["ts"][0].value)
    if last is not None and not last < first:
        raise DataError(f"staged partition {path}: rows not sorted by (robot_id, ts) at row {rows_before}")
    return table["robot_id"][-1].as_py(), table["ts"][-1].value


def sort_day(table: pa.Table) -> pa.Table:
    """``table`` (the poses columns, any row order, unique ``(robot_id, ts)``) sorted by ``(robot_id, ts)``.

    In Arrow and numpy, not DuckDB: the strings never move through a sort. ``robot_id`` and
    ``source_file`` are dictionary-encoded (a day has ~100 robots and a few files), the order is one
    ``lexsort`` of (robot rank, ts in microseconds), and the fixed-width columns are taken once.
    Robot ids compare as UTF-8 bytes, as DuckDB's ``order by robot_id`` does.
    """
    if table.num_rows == 0:
        return table.cast(POSES_SCHEMA)
    robots = pc.dictionary_encode(table["robot_id"]).combine_chunks()
    names = robots.dictionary
    by_name = pc.sort_indices(names).to_numpy()
    rank = np.empty(len(names), dtype=np.int64)
    rank[by_name] = np.arange(len(names))
    code = rank[robots.indices.to_numpy()]
    micros = pc.cast(table["ts"], pa.int64()).to_numpy()
    order = np.lexsort((micros, code))
    files = pc.dictionary_encode(table["source_file"]).combine_chunks()
    taken = pa.array(order)
    columns = {
        "robot_id": pc.take(names, pa.array(by_name[code[order]])),
        "ts": pc.take(table["ts"], taken),
        **{c: pc.take(table[c], taken) for c in SERIES},
        "source_file": pc.take(files.dictionary, pc.take(files.indices, taken)),
    }
    return pa.table(columns).cast(POSES_SCHEMA)


def _row_groups(con, params: dict, row_group_rows: int, in_memory: bool) -> Iterator[pa.Table]:
    """The day's poses sorted by ``(robot_id, ts)``, in tables of ``row_group_rows`` rows (the last shorter).

    ``in_memory``: fetch the unsorted rows and :func:`sort_day` them (fast; holds the day). Otherwise
    DuckDB sorts (capped at its memory limit, spilling to disk) and the result is streamed.
    """
    if in_memory:
        table = sort_day(con.sql(load_sql("publish_poses"), params=params).to_arrow_table())
        for offset in range(0, table.num_rows, row_group_rows):
            yield table.slice(offset, row_group_rows).combine_chunks()
        return
    pending: list[pa.RecordBatch] = []
    pending_rows = 0
    sql = f"select * from ({load_sql('publish_poses')}) order by robot_id, ts"
    with con.sql(sql, params=params).to_arrow_reader(batch_size=row_group_rows) as reader:
        for batch in reader:
            while batch.num_rows:
                take = min(batch.num_rows, row_group_rows - pending_rows)
                pending.append(batch.slice(0, take))
                pending_rows += take
                batch = batch.slice(take)
                if pending_rows == row_group_rows:
                    yield pa.Table.from_batches(pending).cast(POSES_SCHEMA)
                    pending, pending_rows = [], 0
    if pending_rows:
        yield pa.Table.from_batches(pending).cast(POSES_SCHEMA)


def write_poses(con, params: dict, path: Path, row_group_rows: int, in_memory: bool = True) -> tuple[int, int]:
    """Write the day's poses (``sql/publish_poses.sql``, sorted by ``(robot_id, ts)``: see
    :func:`_row_groups`) into ``path`` one row group of ``row_group_rows`` at a time, each checked
    against :class:`schemas.poses.Poses` and the sort order across groups before it is written.

    Memory: the day's rows when ``in_memory``, else DuckDB's capped sort plus one row group.
    Returns ``(rows, robots)``.
    """
    rows, robots, last = 0, set(), None
    writer = pq.ParquetWriter(path, POSES_SCHEMA, compression="zstd", write_statistics=True)
    try:
        for table in _row_groups(con, params, row_group_rows, in_memory):
            last = _check(table, path, rows, last)
            robots.update(pc.unique(table["robot_id"]).to_pylist())
            writer.write_table(table, row_group_size=row_group_rows)
            fault_point("lake.publish.write_group")
            rows += table.num_rows
    finally:
        writer.close()
    return rows, len(robots)


def _classify(
    params: dict,
    poses_path: Path,
    staging: Path,
    day: dt.date,
    run_id: str,
    row_group_rows: int,
    memory_sort_rows: int,
    threads: int,
    memory_mb: int,
) -> tuple[int, int, pa.Table, list[tuple]]:
    """Run the day's SQL in a fresh in-memory DuckDB; writes the staged poses file (sorted in memory
    when the day keeps at most ``memory_sort_rows`` rows, else by DuckDB, spilling).

    Returns ``(rows, robots, quarantine table, per-file counts)``.
    """
    poses_path.unlink(missing_ok=True)
    con = connect(threads=threads)
    try:
        con.execute(f"set memory_limit = '{int(memory_mb)}MB'")
        con.execute(f"set temp_directory = {sql_string_literal(staging / 'spill')}")
        # read_parquet's row estimate after `rule is null` can be ~1 row, and DuckDB then builds the
        # semi/anti join hash table on the whole day instead of the few repeated keys: out of memory.
        con.execute("set disabled_optimizers = 'build_side_probe_side'")
        con.execute("create temp table dup_keys as " + load_sql("publish_dup_keys"), params)
        con.execute("create temp table dup_rows as " + load_sql("publish_dup_rows"), params)
        counts = con.execute(load_sql("publish_counts"), params).fetchall()
        in_memory = sum(c[2] for c in counts) <= memory_sort_rows
        rows, robots = write_poses(con, params, poses_path, row_group_rows, in_memory=in_memory)
        quarantine = con.sql(load_sql("publish_quarantine"), params={**params, "day": day, "run_id": run_id})
        quarantine = quarantine.to_arrow_table().cast(QUARANTINE_SCHEMA)
    finally:
        con.close()
    return rows, robots, quarantine, counts


def publish_day(
    lake: Path,
    day: dt.date,
    shas: list[str],
    run_id: str,
    *,
    row_group_rows: int = 1_000_000,
    threads: int = 2,
    memory_mb: int = 2048,
    memory_sort_rows: int = 16_000_000,
) -> DayResult:
    """Publish day ``day`` from the landed fragments of the file versions ``shas``.

    ``memory_sort_rows``: a day keeping at most this many rows is sorted in memory (:func:`sort_day`),
    a larger one by DuckDB under ``memory_mb`` (spilling to ``LAKE/.staging``).

    With no fragments the day's partitions are removed (the last file that held it was replaced).
    """
    lake = Path(lake)
    final_poses = layout.day_dir(lake, layout.POSES, day)
    final_quarantine = layout.day_dir(lake, layout.QUARANTINE, day)
    fragments = [layout.landed_fragment(lake, day, sha) for sha in shas]
    missing = [str(p) for p in fragments if not p.is_file()]
    if missing:
        raise DataError(f"day {day}: landed fragment(s) missing: {', '.join(missing)}; re-ingest the source")
    staging = layout.staging_root(lake) / f"publish-{day.isoformat()}-{uuid.uuid4().hex[:8]}"
    if not fragments:
        staging.mkdir(parents=True, exist_ok=True)
        remove_dir_atomic(final_poses, staging)
        remove_dir_atomic(final_quarantine, staging)
        staging.rmdir()
        return DayResult(day, 0, 0, 0, 0, 0, 0, "", (), {}, removed=True)
    staged_poses = staging / "poses" / layout.day_name(day)
    staged_quarantine = staging / "quarantine" / layout.day_name(day)
    staged_poses.mkdir(parents=True)
    params = {"files": [str(p) for p in fragments]}
    try:
        rows, robots, quarantine, counts = _classify(
            params,
            staged_poses / layout.PART,
            staging,
            day,
            run_id,
            row_group_rows,
            memory_sort_rows,
            threads,
            memory_mb,
        )
    except duckdb.OutOfMemoryException as exc:  # DuckDB could not spill enough: once more with room
        log.warning("day %s: %s; retrying with %d MiB and 1 thread", day, str(exc).splitlines()[0], 2 * memory_mb)
        rows, robots, quarantine, counts = _classify(
            params, staged_poses / layout.PART, staging, day, run_id, row_group_rows, memory_sort_rows, 1, 2 * memory_mb
        )
    fault_point("lake.publish.staged")
    expected = sum(c[2] for c in counts)
    _verify(staged_poses / layout.PART, POSES_SCHEMA, expected)
    if rows != expected:
        raise DataError(f"staged partition {staged_poses / layout.PART}: {rows} rows written, {expected} expected")
    rejected = quarantine.filter(pc.equal(quarantine["action"], "quarantined"))
    by_rule = {
        row["rule"]: row["rule_count"] for row in rejected.group_by("rule").aggregate([("rule", "count")]).to_pylist()
    }
    if quarantine.num_rows:
        Quarantine.validate(quarantine)
        _write(quarantine, staged_quarantine / layout.PART, row_group_rows)
        _verify(staged_quarantine / layout.PART, QUARANTINE_SCHEMA, quarantine.num_rows)
    before_swap(day, staging)
    if rows:
        replace_dir_atomic(staged_poses, final_poses)
    else:
        remove_dir_atomic(final_poses, staging)
    fault_point("lake.publish.between_swaps")
    if quarantine.num_rows:
        replace_dir_atomic(staged_quarantine, final_quarantine)
    else:
        remove_dir_atomic(final_quarantine, staging)
    shutil.rmtree(staging, ignore_errors=True)
    fault_point("lake.publish.swapped")
    part = final_poses / layout.PART
    return DayResult(
        day=day,
        rows=rows,
        robots=robots,
        rows_quarantined=sum(c[4] for c in counts),
        rows_duplicate=sum(c[3] for c in counts),
        rows_conflicting=sum(c[5] for c in counts),
        rows_merged=sum(c[6] for c in counts),
        bytes=part.stat().st_size if rows else 0,
        content_sha256=sha256_file(part) if rows else "",
        counts=tuple((c[0], c[1], c[2], c[3], c[4], c[6]) for c in counts),
        quarantined_by_rule=by_rule,
    )

"""A lake's content fingerprint and its invariants (helpers for the kill-point tests).

:func:`lake_fingerprint` hashes what a reader of the lake can observe, independent of row and
file order and of which run wrote it: the catalog's ``files``, ``file_days``, ``partitions`` and
``dirty_days`` rows (minus run ids and wall-clock stamps), the bytes of every published poses file,
and the rows of every published quarantine file (minus ``run_id``). Two lakes with equal
fingerprints hold the same data, the same accounting and the same published bytes.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pyarrow.parquet as pq

from pincode.lake import layout
from pincode.lake.duck import connect

#: catalog table -> columns that identify content (run ids and wall-clock times left out)
CATALOG_COLUMNS = {
    "files": "path, sha256, size_bytes, status, reason, warnings, rows_in, rows_kept, rows_duplicate, "
    "rows_quarantined, first_ts, last_ts",
    "file_days": "sha256, date, rows_in, rows_kept, rows_duplicate, rows_quarantined",
    "partitions": "date, rows, robots, rows_quarantined, rows_duplicate, bytes, content_sha256, files",
    "dirty_days": "date",
}
VOLATILE = ("run_id",)
"""Columns of published quarantine files that name the run that wrote them."""


def catalog_rows(lake: Path) -> dict[str, list[tuple]]:
    """Content rows of each catalog table, sorted (read-only connection)."""
    con = connect(layout.catalog_path(lake), read_only=True)
    try:
        return {
            table: sorted(con.execute(f"select {cols} from {table}").fetchall(), key=repr)
            for table, cols in CATALOG_COLUMNS.items()
        }
    finally:
        con.close()


def published_files(lake: Path) -> list[Path]:
    """Every file a reader's glob can reach (``poses/date=*/part-*``, ``quarantine/*/part-*``)."""
    return sorted(
        list((lake / layout.POSES).glob("date=*/part-*.parquet"))
        + list((lake / layout.QUARANTINE).glob("*/part-*.parquet"))
    )


def _rows_digest(path: Path) -> str:
    table = pq.read_table(path)
    table = table.drop_columns([c for c in VOLATILE if c in table.column_names])
    rows = sorted(repr(row) for row in table.to_pylist())
    return hashlib.sha256("\n".join(rows).encode()).hexdigest()


def lake_fingerprint(lake: Path) -> str:
    """SHA-256 over catalog content rows and published file contents (order-independent)."""
    lake = Path(lake)
    parts = [f"{table}:{row!r}" for table, rows in catalog_rows(lake).items() for row in rows]
    for path in published_files(lake):
        rel = path.relative_to(lake).as_posix()
        if rel.startswith(layout.POSES + "/"):
            parts.append(f"{rel}:bytes:{hashlib.sha256(path.read_bytes()).hexdigest()}")
        else:
            parts.append(f"{rel}:rows:{_rows_digest(path)}")
    return hashlib.sha256("\n".join(sorted(parts)).encode()).hexdigest()


def readable_everywhere(lake: Path) -> list[str]:
    """Problems with the published files: each must read whole (every row group, every column)."""
    problems = []
    for path in published_files(Path(lake)):
        try:
            meta = pq.read_metadata(path)
            table = pq.read_table(path)
        except Exception as exc:  # noqa: BLE001 - any failure to read is the finding
            problems.append(f"{path}: unreadable: {exc}")
            continue
        if table.num_rows != meta.num_rows:
            problems.append(f"{path}: {table.num_rows} rows read, footer says {meta.num_rows}")
    return problems


def invariants(lake: Path) -> list[str]:
    """Problems with a lake at rest (after a successful run); empty when it is consistent.

    - no duplicate ``(robot_id, ts)`` in poses, no duplicate ``(path, sha256)`` in ``files``;
    - every published file reads whole; no staging or ``.tmp-`` leftovers;
    - catalog = files: ``partitions`` lists exactly the published poses days, with their row counts
      and SHA-256; no dirty day is left; every landed fragment belongs to a live file version and
      every live file version's fragments exist; each file row's accounting adds up.
    """
    lake = Path(lake)
    problems = readable_everywhere(lake)
    con = connect()
    try:
        glob = str(lake / layout.POSES / "date=*" / "part-*.parquet")
        if list((lake / layout.POSES).glob("date=*/part-*.parquet")):
            dups = con.execute(
                "select count(*) from (select robot_id, ts from read_parquet(?) group by all having count(*) > 1)",
                [glob],
            ).fetchall()[0][0]
            if dups:
                problems.append(f"poses: {dups} duplicate (robot_id, ts) keys")
    finally:
        con.close()
    leftovers = [str(p) for p in lake.rglob("*") if p.name.startswith(".tmp-") or ".staging" in p.parts]
    if leftovers:
        problems.append(f"leftovers: {leftovers[:5]}")
    cat = connect(layout.catalog_path(lake), read_only=True)
    try:
        dup_files = cat.execute(
            "select count(*) from (select path, sha256 from files group by all having count(*) > 1)"
        ).fetchall()[0][0]
        if dup_files:
            problems.append(f"files: {dup_files} duplicate (path, sha256) rows")
        bad_sum = cat.execute(
            "select path from files where rows_in <> rows_kept + rows_duplicate + rows_quarantined "
            "and status in ('ingested', 'landed')"
        ).fetchall()
        if bad_sum:
            problems.append(f"files: accounting does not add up for {bad_sum[:3]}")
        dirty = cat.execute("select date from dirty_days").fetchall()
        if dirty:
            problems.append(f"dirty days left: {dirty}")
        not_ingested = cat.execute("select path, status from files where status = 'landed'").fetchall()
        if not_ingested:
            problems.append(f"files still 'landed' (never marked ingested): {not_ingested[:3]}")
        parts = {
            row[0].isoformat(): (row[1], row[2])
            for row in cat.execute("select date, rows, content_sha256 from partitions").fetchall()
        }
        live = {
            row[0] for row in cat.execute("select sha256 from files where status in ('landed', 'ingested')").fetchall()
        }
        live_days = {
            (row[0], row[1].isoformat())
            for row in cat.execute(
                "select d.sha256, d.date from file_days d join files f using (sha256) "
                "where f.status in ('landed', 'ingested') and d.date is not null"
            ).fetchall()
        }
    finally:
        cat.close()
    on_disk = {}
    for path in (lake / layout.POSES).glob("date=*/part-*.parquet"):
        day = path.parent.name.removeprefix("date=")
        on_disk[day] = (pq.read_metadata(path).num_rows, hashlib.sha256(path.read_bytes()).hexdigest())
    if on_disk != parts:
        problems.append(f"catalog partitions {parts} differ from the files on disk {on_disk}")
    fragments = {(p.stem, p.parent.name.removeprefix("date=")) for p in (lake / layout.LANDED).glob("date=*/*.parquet")}
    if fragments != live_days:
        problems.append(
            f"landed fragments {sorted(fragments - live_days)[:3]} unowned, {sorted(live_days - fragments)[:3]} missing"
        )
    if {sha for sha, _ in fragments} - live:
        problems.append("landed fragments of file versions that are not live")
    return problems

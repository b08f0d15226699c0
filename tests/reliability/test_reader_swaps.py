"""Scenario 1, the reader: ``pincode sql`` never fails while days are swapped in under it.

Finding (fixed here): DuckDB opens a Parquet file more than once per query, so a plain query that
races an atomic day exchange can fail ("Prefetch registered for bytes outside file", thrift
errors); ``pincode.lake.views.fetch_consistent`` (used by ``pincode sql``) reruns such a statement.
"""

from __future__ import annotations

import threading

import duckdb
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pincode.cli.sql import run_query
from pincode.core.atomic import replace_dir_atomic
from pincode.lake.views import fetch_consistent, open_lake

SIZES = (300, 450, 600)


def _version(folder, k):
    folder.mkdir(parents=True)
    n = SIZES[k % len(SIZES)]
    ts = pa.array(np.arange(n) * 1_000_000 + 1_767_600_000_000_000, type=pa.timestamp("us", tz="UTC"))
    table = pa.table(
        {
            "robot_id": pa.array([f"r{k % len(SIZES)}"] * n),
            "ts": ts,
            **{c: np.full(n, float(k % len(SIZES))) for c in ("x", "y", "theta", "v", "omega")},
            "source_file": pa.array(["s"] * n),
        }
    )
    pq.write_table(table, folder / "part-0.parquet", row_group_size=100)


ANSWERS = 300
"""Answers the reader needs (every 50th from ``run_query``, the rest from ``fetch_consistent``)."""
SWAPS = 60
"""Day swaps that must complete while the reader runs, so that queries really race them."""
MAX_QUERIES = 20_000
"""The reader's cap: it stops at ``ANSWERS`` answers once ``SWAPS`` swaps and every version were seen."""


def test_pincode_sql_never_fails_and_sees_whole_days_during_swaps(tmp_path):
    """Pass: while a thread swaps day folders of 300/450/600 rows in with the atomic exchange,
    ``fetch_consistent`` over the views (what ``pincode sql`` runs; ``run_query`` itself is polled
    too) answering ``count(*), min(x), max(x)`` never raises and every answer is one whole version
    (rows and value agree); the reader goes on until it has ``ANSWERS`` answers, ``SWAPS`` swaps
    happened meanwhile and it saw all three versions (bounded by events, not by wall time; more than
    ``MAX_QUERIES`` queries fails). Raw DuckDB failures in the same race are printed (why the retry
    exists)."""
    lake = tmp_path / "lake"
    day = lake / "poses" / "date=2026-01-05"
    _version(tmp_path / "v0", 0)
    replace_dir_atomic(tmp_path / "v0", day)
    stop = threading.Event()
    swaps = [0]
    swap_errors: list[str] = []

    def swapper():
        k = 0
        try:
            while not stop.is_set():
                k += 1
                _version(tmp_path / ".staging" / f"v{k}", k)
                replace_dir_atomic(tmp_path / ".staging" / f"v{k}", day)
                swaps[0] = k
        except Exception as exc:  # noqa: BLE001 - reported by the test
            swap_errors.append(repr(exc))

    thread = threading.Thread(target=swapper)
    answers, queries, errors, raw_failures, versions = 0, 0, [], 0, set()
    query = "select count(*) as n, min(x) as lo, max(x) as hi from poses"
    raw = duckdb.connect()
    con = open_lake(lake)
    glob = f"{day}/part-*.parquet"
    thread.start()
    try:
        first = swaps[0]
        while answers < ANSWERS or swaps[0] - first < SWAPS or len(versions) < len(SIZES):
            assert queries < MAX_QUERIES and not swap_errors and thread.is_alive(), (
                f"{queries} queries, {answers} answers, {swaps[0] - first} swaps, versions {sorted(versions)}; "
                f"swapper: {swap_errors}"
            )
            queries += 1
            try:
                _, rows = run_query(lake, query, {}) if answers % 50 == 0 else fetch_consistent(con, query)
            except Exception as exc:  # noqa: BLE001 - the finding
                errors.append(repr(exc))
                continue
            n, lo, hi = rows[0]
            if n == 0 or lo != hi or SIZES[int(lo)] != n:  # n == 0: no day at all
                errors.append(f"mixed answer {rows[0]}")
            versions.add(int(lo))
            answers += 1
            try:
                raw.execute("select count(*) from read_parquet(?)", [glob]).fetchall()
            except duckdb.Error:
                raw_failures += 1
    finally:
        stop.set()
        thread.join()
        raw.close()
        con.close()
    print(
        f"pincode sql answers: {answers}, failures: {len(errors)}, swaps meanwhile: {swaps[0] - first}; "
        f"raw DuckDB failures: {raw_failures}"
    )
    assert errors == [] and swap_errors == []

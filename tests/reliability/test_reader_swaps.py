"""Scenario 1, the reader: ``pincode sql`` never fails while days are swapped in under it.

Finding (fixed here): DuckDB opens a Parquet file more than once per query, so a plain query that
races an atomic day exchange can fail ("Prefetch registered for bytes outside file", thrift
errors); ``pincode.lake.views.fetch_consistent`` (used by ``pincode sql``) reruns such a statement.
"""

from __future__ import annotations

import threading
import time

import duckdb
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pincode.atomic import replace_dir_atomic
from pincode.cli.sql import run_query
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


def test_pincode_sql_never_fails_and_sees_whole_days_during_swaps(tmp_path):
    """Pass: for 3 s a thread swaps day folders of 300/450/600 rows in with the atomic exchange;
    ``fetch_consistent`` over the views (what ``pincode sql`` runs; ``run_query`` itself is polled
    too) answering ``count(*), min(x), max(x)`` never raises and every answer is one whole version
    (rows and value agree). Raw DuckDB failures in the same race are printed (why the retry exists)."""
    lake = tmp_path / "lake"
    day = lake / "poses" / "date=2026-01-05"
    _version(tmp_path / "v0", 0)
    replace_dir_atomic(tmp_path / "v0", day)
    stop = threading.Event()

    def swapper():
        k = 0
        while not stop.is_set():
            k += 1
            _version(tmp_path / ".staging" / f"v{k}", k)
            replace_dir_atomic(tmp_path / ".staging" / f"v{k}", day)

    thread = threading.Thread(target=swapper)
    thread.start()
    answers, errors, raw_failures = 0, [], 0
    query = "select count(*) as n, min(x) as lo, max(x) as hi from poses"
    raw = duckdb.connect()
    con = open_lake(lake)
    glob = f"{day}/part-*.parquet"
    try:
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            try:
                _, rows = run_query(lake, query, {}) if answers % 50 == 0 else fetch_consistent(con, query)
            except Exception as exc:  # noqa: BLE001 - the finding
                errors.append(repr(exc))
                continue
            n, lo, hi = rows[0]
            if lo != hi or SIZES[int(lo)] != n:
                errors.append(f"mixed answer {rows[0]}")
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
    print(f"pincode sql answers: {answers}, failures: {len(errors)}; raw DuckDB failures: {raw_failures}")
    assert errors == []
    assert answers > 10

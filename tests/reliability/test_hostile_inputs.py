"""Scenario 2: corrupt and hostile input is quarantined or handled with a named reason, other days
are unaffected, and nothing is ever read silently in part.

Also proven elsewhere (referenced, not repeated): ``tests/lake/test_lake_bad_inputs.py`` (truncated
Parquet, CSV renamed .parquet, empty files, missing/renamed columns, extra columns, text in x,
epoch milliseconds, NaN/inf, out-of-order and duplicate timestamps, duplicate content, late files,
truncated gzip CSV, sentinel coordinates).
"""

from __future__ import annotations

import datetime as dt
from collections import Counter

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.lake.views import open_lake
from pincode.schemas.quarantine import FILE_RULES
from tests.reliability import fleet
from tests.reliability.lakecheck import invariants

RELAXED = IngestConfig(quarantine_error_fraction=1.0, file_error_fraction=1.0)
FLIPS = 16


def _query(lake, sql, params=None):
    con = open_lake(lake)
    try:
        return con.execute(sql, params or []).fetchall()
    finally:
        con.close()


def _catalog(lake):
    from pincode.lake.catalog import open_catalog

    con = open_catalog(lake)
    try:
        return {
            row[0].rsplit("/", 1)[-1]: row[1:]
            for row in con.execute(
                "select path, status, reason, rows_in, rows_kept, rows_duplicate, rows_quarantined from files"
            ).fetchall()
        }
    finally:
        con.close()


def _day(k: int) -> str:
    return (dt.date(2026, 2, 1) + dt.timedelta(days=k)).isoformat()


def test_bit_flipped_parquet_is_rejected_or_fully_accounted(tmp_path):
    """Pass: of 16 Parquet files with one seeded byte flipped each (anywhere: data pages, page
    headers, footer, magic), every file is either rejected whole under a named file rule or
    ingested with every footer row accounted for (rows_in = 60 = kept + duplicate + quarantined,
    and the lake holds exactly rows_kept rows from it): never a silent partial read. The good day
    is untouched. Prints the outcome counts (the figure in docs/reliability.md), including files
    whose flip changed values without any error (Parquet pages carry no checksum by default)."""
    source = tmp_path / "src"
    source.mkdir()
    good = fleet.robot_frame(_day(0), ("good1", "good2"), seconds=30)
    good.to_parquet(source / f"poses_{_day(0)}.parquet", index=False)
    rng = np.random.default_rng(7)
    for k in range(1, FLIPS + 1):
        path = source / f"poses_{_day(k)}.parquet"
        pq.write_table(
            pa.Table.from_pandas(fleet.robot_frame(_day(k), ("a", "b"), seconds=30, seed=k), preserve_index=False),
            path,
            compression="snappy",
        )
        data = bytearray(path.read_bytes())
        position = int(rng.integers(0, len(data)))
        data[position] ^= 1 << int(rng.integers(0, 8))
        path.write_bytes(bytes(data))
    lake = tmp_path / "lake"
    ingest(source, lake, RELAXED)
    files = _catalog(lake)
    outcomes = Counter()
    per_file = dict(_query(lake, "select source_file, count(*) from poses group by 1"))
    for k in range(1, FLIPS + 1):
        name = f"poses_{_day(k)}.parquet"
        status, reason, rows_in, kept, dup, quar = files[name]
        if status == "quarantined":
            rule = reason.split(":")[0]
            assert rule in FILE_RULES, reason
            outcomes[rule] += 1
            assert not any(path.endswith(name) for path in per_file)
            continue
        assert status == "ingested"
        assert rows_in == 60 and kept + dup + quar == 60, (name, rows_in, kept, dup, quar)
        assert sum(n for path, n in per_file.items() if path.endswith(name)) == kept
        if quar:
            outcomes["ingested, rows quarantined"] += 1
            continue
        original = fleet.robot_frame(_day(k), ("a", "b"), seconds=30, seed=k)
        stored = _query(
            lake, "select x, y, theta, v, omega from poses where source_file like ? order by robot_id, ts", [f"%{name}"]
        )
        same = np.allclose(np.array(stored), original[["x", "y", "theta", "v", "omega"]].to_numpy(), rtol=0, atol=1e-12)
        outcomes["ingested, identical" if same else "ingested, values silently changed"] += 1
    print("bit flips:", dict(outcomes))
    assert _query(lake, "select count(*) from poses where date = ?", [dt.date(2026, 2, 1)]) == [(60,)]
    assert invariants(lake) == []


def _hostile_source(folder):
    """One day per case; the robot id names the case. Returns the expected rule per robot."""
    folder.mkdir()
    base = fleet.robot_frame(_day(0), ("ref",), seconds=20)
    base["ts"] = base["ts"].dt.floor("ms")  # representable in every unit below
    base.to_parquet(folder / f"poses_{_day(0)}.parquet", index=False)
    # timestamp units and time zones: the same instants, written four ways (robot per way)
    instants = base["ts"]
    t_ns = pa.table(
        {
            "robot_id": ["ns"] * 20,
            "ts": pa.array(instants.astype("datetime64[ns, UTC]")),
            "x": base["x"],
            "y": base["y"],
            "theta": base["theta"],
        }
    )
    pq.write_table(t_ns, folder / f"poses_{_day(0)}_ns.parquet")
    t_ms = pa.table(
        {
            "robot_id": ["ms_naive"] * 20,
            "ts": pa.array(instants.dt.tz_localize(None).astype("datetime64[ms]")),
            "x": base["x"],
            "y": base["y"],
            "theta": base["theta"],
        }
    )
    pq.write_table(t_ms, folder / f"poses_{_day(0)}_ms.parquet")
    local = base.assign(robot_id="offset", ts=instants.dt.tz_convert("Asia/Tokyo").map(lambda t: t.isoformat()))
    local.to_csv(folder / f"poses_{_day(0)}_tokyo.csv", index=False)
    epoch = base.assign(robot_id="epoch_s", ts=instants.astype("int64") / 1e6)
    epoch.to_csv(folder / f"poses_{_day(0)}_epoch.csv", index=False)
    # schema drift that is still the contract: float32 and int columns, another column order
    drift = pa.table(
        {
            "theta": pa.array(base["theta"], pa.float32()),
            "x": pa.array(base["x"].round(), pa.int64()),
            "robot_id": ["drift"] * 20,
            "y": pa.array(base["y"], pa.float32()),
            "ts": pa.array(instants),
        }
    )
    pq.write_table(drift, folder / f"poses_{_day(0)}_drift.parquet")
    # huge or nonsense values, one row each, in an otherwise good file of day 1
    day1 = fleet.robot_frame(_day(1), ("hostile",), seconds=12, seed=3)
    day1["robot_id"] = day1["robot_id"].astype(object)
    day1 = day1.astype({"ts": object, "x": object})
    day1["ts"] = day1["ts"].map(lambda t: t.isoformat())
    day1.loc[0, "x"] = 1e308
    day1.loc[1, "y"] = -1e12
    day1.loc[2, "v"] = -1e9
    day1.loc[3, "omega"] = 1e9
    day1.loc[4, "robot_id"] = ""
    day1.loc[5, "ts"] = "9999-01-01T00:00:00+00:00"
    day1.loc[6, "ts"] = "1970-01-01T00:00:00+00:00"
    day1.loc[7, "x"] = "twelve"
    day1.loc[8, "ts"] = "yesterday"
    day1.loc[9, "theta"] = 1e6  # wrapped to (-pi, pi], kept
    day1.to_csv(folder / f"poses_{_day(1)}.csv", index=False)
    # a file named for day 2 that holds times 7 hours later (a local-time export labelled UTC)
    shifted = fleet.robot_frame(_day(2), ("shifted",), seconds=10, start_h=20)
    shifted["ts"] = shifted["ts"] + pd.Timedelta(hours=7)
    shifted.to_parquet(folder / f"poses_{_day(2)}.parquet", index=False)
    return {
        0: "outside_site_bounds",
        1: "outside_site_bounds",
        2: "v_above_limit",
        3: "omega_above_limit",
        4: "missing_robot_id",
        5: "ts_in_future",
        6: "ts_too_early",
        7: "not_numeric",
        8: "ts_unparseable",
    }


def test_hostile_values_units_time_zones_and_drift(tmp_path):
    """Pass: the same instants as Parquet timestamp[ns, UTC], naive timestamp[ms], ISO-8601 with a
    +09:00 offset and epoch seconds all land on the reference robot's UTC timestamps; float32/int
    columns in another order are accepted with the same values; in a day-1 file each of 9 nonsense
    rows is quarantined under its named rule (site bounds, v/omega limits, empty robot id, year
    9999, 1970, text, unparseable time) and the other 3 rows are kept (theta 1e6 wrapped); a file
    named for day 2 whose times spill past its day + slack has those rows quarantined as
    ts_outside_declared_range; every other day is unaffected."""
    source = tmp_path / "src"
    expected = _hostile_source(source)
    lake = tmp_path / "lake"
    ingest(source, lake, RELAXED)
    ref = [r[0] for r in _query(lake, "select ts from poses where robot_id = 'ref' order by ts")]
    assert len(ref) == 20
    for robot in ("ns", "ms_naive", "offset", "epoch_s", "drift"):
        got = [r[0] for r in _query(lake, "select ts from poses where robot_id = ? order by ts", [robot])]
        assert got == ref, robot
    drift_x = _query(lake, "select x from poses where robot_id = 'drift' order by ts")
    assert [r[0] for r in drift_x] == [round(float(v)) for v in fleet.robot_frame(_day(0), ("ref",), seconds=20)["x"]]
    rules = dict(
        _query(lake, "select file_row, rule from quarantine where source_file like '%' || ? ", [f"poses_{_day(1)}.csv"])
    )
    assert rules == expected
    kept = _query(lake, "select count(*), max(abs(theta)) from poses where robot_id = 'hostile'")[0]
    assert kept[0] == 3 and kept[1] <= np.pi
    shifted = Counter(
        r[0]
        for r in _query(lake, "select rule from quarantine where source_file like ?", [f"%poses_{_day(2)}.parquet"])
    )
    kept_shifted = _query(lake, "select count(*) from poses where robot_id = 'shifted'")[0][0]
    assert set(shifted) == {"ts_outside_declared_range"} and shifted["ts_outside_declared_range"] + kept_shifted == 10
    assert kept_shifted < 10
    assert invariants(lake) == []


def test_shuffled_rows_give_the_same_lake(tmp_path):
    """Pass: a day's rows in random order publish exactly the rows of the sorted file, in the same
    (robot_id, ts) order, so readers and the dataset cannot tell them apart."""
    frame = fleet.robot_frame(_day(0), ("r1", "r2", "r3"), seconds=40)
    lakes = []
    for name, rows in (("sorted", frame), ("shuffled", frame.sample(frac=1.0, random_state=3))):
        source = tmp_path / name
        source.mkdir()
        rows.to_parquet(source / f"poses_{_day(0)}.parquet", index=False)
        ingest(source, tmp_path / f"lake-{name}", RELAXED)
        lakes.append(tmp_path / f"lake-{name}")
    tables = [
        pq.read_table(lake / "poses" / f"date={_day(0)}" / "part-0.parquet").drop_columns(["source_file"])
        for lake in lakes
    ]
    assert tables[0].num_rows == 120 and tables[0].equals(tables[1])


def test_two_hour_gap_ends_a_segment_and_no_window_spans_it(tmp_path):
    """Pass: a robot silent for 2 hours keeps every raw row in the lake; resampling to 1 Hz gives
    two segments (one either side of the gap, gap rule: max_gap_s) and no 1 Hz sample inside it."""
    from pincode.data.config import DatasetConfig
    from pincode.data.resample import resample_lake

    before = fleet.robot_frame(_day(0), ("gappy",), seconds=90, start_h=8)
    after = fleet.robot_frame(_day(0), ("gappy",), seconds=90, start_h=10, seed=1)
    after["ts"] = after["ts"] + pd.Timedelta(seconds=90)
    source = tmp_path / "src"
    source.mkdir()
    pd.concat([before, after], ignore_index=True).to_parquet(source / f"poses_{_day(0)}.parquet", index=False)
    lake = tmp_path / "lake"
    assert ingest(source, lake, RELAXED).rows_kept == 180
    resample_lake(lake, DatasetConfig())
    segments = _query(lake, "select segment_id, min(ts), max(ts), count(*) from poses_1hz group by 1 order by 2")
    assert len(segments) == 2
    (_, _, end_first, _), (_, start_second, _, _) = segments
    assert (start_second - end_first).total_seconds() > 7000
    inside = _query(lake, "select count(*) from poses_1hz where ts > ? and ts < ?", [end_first, start_second])
    assert inside == [(0,)]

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
"""

from __future__ import annotations

import datetime as dt
import json
import shutil
import time
import uuid
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandera.errors
import pyarrow as pa
import pyarrow.parquet as pq

from pincode.atomic import TMP_PREFIX, replace_dir_atomic, write_text_atomic
from pincode.data.config import DatasetConfig
from pincode.data.partitions import day_folder, digest, file_stat_fingerprint, in_range, list_days, sha256_file
from pincode.data.spline import dedupe_sorted, resample_segment, segment_bounds, spikes, step_speed
from pincode.errors import DataError
from pincode.lake.duck import connect
from pincode.progress import Progress
from pincode.sqlfiles import load_sql
from schemas.poses_1hz import SCHEMA, Poses1Hz

RESAMPLE_VERSION = 2
"""Bumped when the resampling maths change, so every day is recomputed."""
SIDECAR = "_source.json"
PART = "part-0.parquet"
ROBOTS_PER_CHUNK = 16
"""Robots splined per DuckDB read: bounds memory to ~16 robot-days of records."""
DAY_S = 86400
US = 1_000_000
SKIP_COUNTERS = ("nonfinite_rows", "duplicate_timestamps", "near_duplicate_timestamps", "outlier_rows",
                 "jump_splits", "single_record_segments")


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


@dataclass
class _DayCounts:
    input_rows: int = 0
    output_rows: int = 0
    segments: int = 0
    derived_rows: int = 0
    nonfinite_rows: int = 0
    duplicate_timestamps: int = 0
    near_duplicate_timestamps: int = 0
    outlier_rows: int = 0
    jump_splits: int = 0
    single_record_segments: int = 0
    robots: set[str] = field(default_factory=set)


def _day_start_us(day: dt.date) -> int:
    return int(dt.datetime(day.year, day.month, day.day, tzinfo=dt.timezone.utc).timestamp()) * US


def _read_sidecar(folder: Path) -> dict | None:
    try:
        return json.loads((folder / SIDECAR).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _neighbour_files(raw_days: dict[dt.date, list[Path]], day: dt.date) -> list[Path]:
    files: list[Path] = []
    for d in (day - dt.timedelta(days=1), day, day + dt.timedelta(days=1)):
        files.extend(raw_days.get(d, []))
    return files


def _fingerprint(lake: Path, raw_days: dict[dt.date, list[Path]], day: dt.date, config: DatasetConfig) -> str:
    previous = _read_sidecar(day_folder(lake, "poses_1hz", day - dt.timedelta(days=1)))
    return digest({
        "version": RESAMPLE_VERSION,
        "max_gap_s": config.max_gap_s,
        "max_speed_mps": config.max_speed_mps,
        "min_dt_s": config.min_dt_s,
        "edge_pad_s": config.edge_pad_s,
        "inputs": file_stat_fingerprint(_neighbour_files(raw_days, day)),
        "previous_output": (previous or {}).get("output", {}).get("sha256"),
    })


def _carry(con, lake: Path, day: dt.date) -> dict[str, tuple[int, int]]:
    """robot -> (last sample epoch-us, segment_id) of the previous day's published partition."""
    folder = day_folder(lake, "poses_1hz", day - dt.timedelta(days=1))
    files = sorted(str(p) for p in folder.glob("*.parquet")) if folder.is_dir() else []
    if not files:
        return {}
    rows = con.execute(load_sql("resample_carry"), {"files": files}).fetchall()
    return {r[0]: (int(r[1]), int(r[2])) for r in rows}


def _resample_robot(ts_us: np.ndarray, pose: np.ndarray, controls: np.ndarray, day0_us: int,
                    config: DatasetConfig, carry: tuple[int, int] | None, counts: _DayCounts):
    """One robot's records (sorted by time) -> list of (grid epoch-s, series (n,5), segment_id, derived (n,))."""
    own_day = (ts_us >= day0_us) & (ts_us < day0_us + DAY_S * US)
    counts.input_rows += int(own_day.sum())

    def drop(keep: np.ndarray, counter: str):
        nonlocal ts_us, pose, controls, own_day
        if keep.all():  # the common case: no copies
            return
        setattr(counts, counter, getattr(counts, counter) + int((~keep & own_day).sum()))
        ts_us, pose, controls, own_day = ts_us[keep], pose[keep], controls[keep], own_day[keep]

    drop(np.isfinite(pose).all(axis=1), "nonfinite_rows")
    drop(dedupe_sorted(ts_us), "duplicate_timestamps")
    drop(dedupe_sorted(ts_us, int(config.min_dt_s * US)), "near_duplicate_timestamps")
    t = (ts_us - day0_us) / US                           # seconds since the day's midnight
    drop(~spikes(t, pose[:, :2], config.max_speed_mps), "outlier_rows")
    t = (ts_us - day0_us) / US
    jumps = step_speed(t, pose[:, :2]) > config.max_speed_mps if t.shape[0] > 1 else np.zeros(0, dtype=bool)
    counts.jump_splits += int((jumps & own_day[1:]).sum())
    pieces = []
    for i0, i1 in segment_bounds(t, config.max_gap_s, breaks=jumps):
        if i1 - i0 < 2:
            counts.single_record_segments += int(own_day[i0])
            continue
        res = resample_segment(t[i0:i1], pose[i0:i1], controls[i0:i1], lo=0, hi=DAY_S, max_gap_s=config.max_gap_s)
        if res.t.shape[0] == 0:
            continue
        segment_id = day0_us // US + int(np.ceil(t[i0]))
        if carry is not None and ts_us[i0] <= carry[0] <= ts_us[i1 - 1]:
            segment_id = carry[1]
        pieces.append((res.t + day0_us // US, res.series, segment_id, res.derived))
        counts.segments += 1
        counts.derived_rows += int(res.derived.sum())
    return pieces


def _chunk_table(robots: list[str], pieces_per_robot: list[list]) -> pa.Table:
    """Arrow table of one robot chunk's pieces, in robot then time order."""
    codes, secs, series, seg_ids, derived = [], [], [], [], []
    for code, pieces in enumerate(pieces_per_robot):
        for grid_s, values, segment_id, is_derived in pieces:
            n = grid_s.shape[0]
            codes.append(np.full(n, code, dtype=np.int32))
            secs.append(grid_s)
            series.append(values)
            seg_ids.append(np.full(n, segment_id, dtype=np.int64))
            derived.append(is_derived)

    if not codes:
        return SCHEMA.empty_table()
    values = np.concatenate(series)
    if not np.isfinite(values).all():
        raise DataError("internal: resampling produced a non-finite value (refusing to publish)")
    robot_col = pa.DictionaryArray.from_arrays(pa.array(np.concatenate(codes)), pa.array(robots, pa.string()))
    return pa.table([
        robot_col.cast(pa.string()),
        pa.array(np.concatenate(secs) * US, type=pa.timestamp("us", tz="UTC")),
        *[pa.array(values[:, k]) for k in range(5)],
        pa.array(np.concatenate(seg_ids)),
        pa.array(np.concatenate(derived)),
    ], schema=SCHEMA)


def _sorted_records(data: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``sql/resample_read_poses.sql`` columns -> ``(robot code (n,), ts_us (n,), pose (n, 3), controls (n, 2))``
    sorted by (robot code, ts_us); absent controls are NaN."""
    code = np.asarray(data["robot"], dtype=np.int64)
    ts_us = np.asarray(data["ts_us"], dtype=np.int64)
    order = np.lexsort((ts_us, code))
    pose = np.empty((order.shape[0], 3))
    controls = np.empty((order.shape[0], 2))
    for k, c in enumerate(("x", "y", "theta")):
        pose[:, k] = np.asarray(data[c], dtype=np.float64)[order]
    for k, c in enumerate(("v", "omega")):
        controls[:, k] = np.ma.filled(np.ma.asarray(data[c], dtype=np.float64), np.nan)[order]
    return code[order], ts_us[order], pose, controls


def resample_day(con, lake: Path, raw_days: dict[dt.date, list[Path]], day: dt.date,
                 config: DatasetConfig, fingerprint: str) -> _DayCounts:
    """Resample one day and publish ``poses_1hz/date=day`` atomically; returns its counts."""
    day0_us = _day_start_us(day)
    files = [str(p) for p in _neighbour_files(raw_days, day)]
    t0_us, t1_us = day0_us - config.edge_pad_s * US, day0_us + (DAY_S + config.edge_pad_s) * US
    robots = [r[0] for r in con.execute(load_sql("resample_robots"),
                                        {"files": files, "t0_us": t0_us, "t1_us": t1_us}).fetchall()]
    carry = _carry(con, lake, day)
    final = day_folder(lake, "poses_1hz", day)
    for stale in final.parent.glob(f"{TMP_PREFIX}{final.name}.*"):   # left by a killed run (one writer per lake)
        shutil.rmtree(stale, ignore_errors=True)
    stage = final.with_name(f"{TMP_PREFIX}{final.name}.{uuid.uuid4().hex[:8]}")
    stage.mkdir(parents=True)
    counts = _DayCounts()
    try:
        with pq.ParquetWriter(stage / PART, SCHEMA, compression="zstd") as writer:
            for c0 in range(0, len(robots), ROBOTS_PER_CHUNK):
                chunk = robots[c0:c0 + ROBOTS_PER_CHUNK]
                data = con.sql(load_sql("resample_read_poses"), params={
                    "files": files, "t0_us": t0_us, "t1_us": t1_us, "robots": chunk,
                    "r0": chunk[0], "r1": chunk[-1]}).fetchnumpy()
                code, ts_us, pose, controls = _sorted_records(data)
                bounds = np.flatnonzero(np.r_[True, code[1:] != code[:-1], True]) if code.size else np.array([0])
                names, pieces = [], []
                for a, b in zip(bounds[:-1], bounds[1:]):
                    name = chunk[int(code[a])]
                    names.append(name)
                    pieces.append(_resample_robot(ts_us[a:b], pose[a:b], controls[a:b], day0_us, config,
                                                  carry.get(name), counts))
                    if pieces[-1]:
                        counts.robots.add(name)
                table = _chunk_table(names, pieces)
                if table.num_rows:
                    try:
                        Poses1Hz.validate(table, lazy=True)
                    except pandera.errors.SchemaErrors as exc:
                        raise DataError(f"poses_1hz date={day}: robots {chunk[0]} .. {chunk[-1]} break the schema "
                                        f"(nothing published): {exc}") from exc
                    writer.write_table(table)
                    counts.output_rows += table.num_rows
        out = stage / PART
        sidecar = {
            "fingerprint": fingerprint, "day": day.isoformat(),
            "output": {"file": PART, "size": out.stat().st_size, "sha256": sha256_file(out)},
            "rows": counts.output_rows, "robots": len(counts.robots), "segments": counts.segments,
            "derived_rows": counts.derived_rows,
        }
        write_text_atomic(stage / SIDECAR, json.dumps(sidecar, indent=1, sort_keys=True))
        replace_dir_atomic(stage, final)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
    return counts


def resample_lake(lake: str | Path, config: DatasetConfig, progress: Progress | None = None) -> ResampleSummary:
    """Resample every raw day of ``LAKE/poses`` in the config's range to ``LAKE/poses_1hz``.

    Days are processed in order (the segment carry flows forward); unchanged days are skipped.

    Raises:
        DataError: the lake has no raw poses in the requested range.
    """
    started = time.monotonic()
    lake = Path(lake)
    raw_days = list_days(lake, "poses")
    todo = in_range(raw_days, *config.day_range)
    if not todo:
        where = f" between {config.start or 'the start'} and {config.end or 'the end'}" if (config.start or config.end) else ""
        raise DataError(f"lake {lake}: no raw poses under {lake / 'poses'}/date=*/{where}; ingest first")
    if progress is not None and progress.total is None:
        progress.total = len(todo)
    totals = _DayCounts()
    written = unchanged = 0
    con = connect(threads=2)
    try:
        for day in todo:
            fingerprint = _fingerprint(lake, raw_days, day, config)
            existing = _read_sidecar(day_folder(lake, "poses_1hz", day))
            if existing is not None and existing.get("fingerprint") == fingerprint \
                    and (day_folder(lake, "poses_1hz", day) / PART).is_file():
                unchanged += 1
            else:
                counts = resample_day(con, lake, raw_days, day, config, fingerprint)
                written += 1
                for name in ("input_rows", "output_rows", "segments", "derived_rows") + SKIP_COUNTERS:
                    setattr(totals, name, getattr(totals, name) + getattr(counts, name))
                totals.robots |= counts.robots
            if progress is not None:
                progress.update(1, note=day.isoformat())
    finally:
        con.close()
    return ResampleSummary(
        days_written=written, days_unchanged=unchanged, robots=len(totals.robots),
        input_rows=totals.input_rows, output_rows=totals.output_rows, segments=totals.segments,
        derived_rows=totals.derived_rows,
        skipped={name: getattr(totals, name) for name in SKIP_COUNTERS},
        seconds=time.monotonic() - started)

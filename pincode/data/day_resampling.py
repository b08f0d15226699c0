"""One day of the 1 Hz resampling (what :mod:`pincode.data.resample` runs for each day, in this process
or, chunk by chunk, in :mod:`pincode.data.resample_pool`'s workers): the owner of the maths and the files.

- :func:`day_spec`: what day D reads (the raw files of D-1, D, D+1, the padded window, its robots);
- :func:`resample_chunk`: one chunk of :data:`ROBOTS_PER_CHUNK` robots read, de-duplicated, split
  into segments, splined (:mod:`pincode.data.spline`) and validated; a segment holding the previous
  day's last sample takes its ``segment_id`` (:func:`previous_day_carry`);
- :func:`write_day`: the chunks staged, with the ``_source.json`` sidecar, and swapped in atomically;
- :func:`day_fingerprint` and :func:`is_unchanged`: a day whose inputs are unchanged is skipped;
- :func:`resample_day`: the three in order, in this process.
"""

from __future__ import annotations

import datetime as dt
import json
import shutil
import uuid
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandera.errors
import pyarrow as pa
import pyarrow.parquet as pq

from pincode.core.atomic import TMP_PREFIX, replace_dir_atomic, write_text_atomic
from pincode.core.channels import POSE
from pincode.core.checksums import sha256_file
from pincode.core.errors import DataError
from pincode.core.sqlfiles import load_sql
from pincode.data.config import DatasetConfig
from pincode.data.partitions import digest, file_stat_fingerprint
from pincode.data.spline import dedupe_sorted, resample_segment, segment_bounds, spikes, step_speed
from pincode.lake.layout import day_dir
from pincode.schemas.poses_1hz import SCHEMA, Poses1Hz

RESAMPLE_VERSION = 2
"""Bumped when the resampling maths change, so every day is recomputed."""
SIDECAR = "_source.json"
PART = "part-0.parquet"
ROBOTS_PER_CHUNK = 16
"""Robots splined per DuckDB read: bounds memory to ~16 robot-days of records."""
DAY_S = 86400
US = 1_000_000
SKIP_COUNTERS = (
    "nonfinite_rows",
    "duplicate_timestamps",
    "near_duplicate_timestamps",
    "outlier_rows",
    "jump_splits",
    "single_record_segments",
)


@dataclass
class DayCounts:
    """One day's (or one robot chunk's) counts; the fields of :class:`ResampleSummary`."""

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

    def add(self, other: DayCounts) -> None:
        """Add ``other``'s counts to these (robots: the union)."""
        for name in ("input_rows", "output_rows", "segments", "derived_rows") + SKIP_COUNTERS:
            setattr(self, name, getattr(self, name) + getattr(other, name))
        self.robots |= other.robots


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


def day_fingerprint(lake: Path, raw_days: dict[dt.date, list[Path]], day: dt.date, config: DatasetConfig) -> str:
    previous = _read_sidecar(day_dir(lake, "poses_1hz", day - dt.timedelta(days=1)))
    return digest(
        {
            "version": RESAMPLE_VERSION,
            "max_gap_s": config.max_gap_s,
            "max_speed_mps": config.max_speed_mps,
            "min_dt_s": config.min_dt_s,
            "edge_pad_s": config.edge_pad_s,
            "inputs": file_stat_fingerprint(_neighbour_files(raw_days, day)),
            "previous_output": (previous or {}).get("output", {}).get("sha256"),
        }
    )


def previous_day_carry(con, lake: Path, day: dt.date) -> dict[str, tuple[int, int]]:
    """robot -> (last sample epoch-us, segment_id) of the previous day's published partition."""
    folder = day_dir(lake, "poses_1hz", day - dt.timedelta(days=1))
    files = sorted(str(p) for p in folder.glob("*.parquet")) if folder.is_dir() else []
    if not files:
        return {}
    rows = con.execute(load_sql("resample_carry"), {"files": files}).fetchall()
    return {r[0]: (int(r[1]), int(r[2])) for r in rows}


def _resample_robot(
    ts_us: np.ndarray,
    pose: np.ndarray,
    controls: np.ndarray,
    day0_us: int,
    config: DatasetConfig,
    carry: tuple[int, int] | None,
    counts: DayCounts,
):
    """One robot's records (sorted by time) -> list of pieces ``(grid epoch-s (n,), series (n, 5),
    segment_id, derived (n,), first record epoch-us, last record epoch-us)``, in time order.

    ``carry``: the robot's (last sample epoch-us, segment_id) in the previous day's partition, or None.
    The two record times bound the segment the piece was splined from: the carry rule (a segment
    holding the previous day's last sample takes that sample's ``segment_id``) reads them, here or,
    with ``carry = None``, later in :func:`pincode.data.resample_pool.apply_carry`.
    """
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
    t = (ts_us - day0_us) / US  # seconds since the day's midnight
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
        pieces.append((res.t + day0_us // US, res.series, segment_id, res.derived, int(ts_us[i0]), int(ts_us[i1 - 1])))
        counts.segments += 1
        counts.derived_rows += int(res.derived.sum())
    return pieces


def _chunk_table(robots: list[str], pieces_per_robot: list[list]) -> pa.Table:
    """Arrow table of one robot chunk's pieces, in robot then time order."""
    codes, secs, series, seg_ids, derived = [], [], [], [], []
    for code, pieces in enumerate(pieces_per_robot):
        for grid_s, values, segment_id, is_derived, *_ in pieces:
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
    return pa.table(
        [
            robot_col.cast(pa.string()),
            pa.array(np.concatenate(secs) * US, type=pa.timestamp("us", tz="UTC")),
            *[pa.array(values[:, k]) for k in range(5)],
            pa.array(np.concatenate(seg_ids)),
            pa.array(np.concatenate(derived)),
        ],
        schema=SCHEMA,
    )


def _sorted_records(data: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``sql/resample_read_poses.sql`` columns -> ``(robot code (n,), ts_us (n,), pose (n, 3), controls (n, 2))``
    sorted by (robot code, ts_us); absent controls are NaN."""
    code = np.asarray(data["robot"], dtype=np.int64)
    ts_us = np.asarray(data["ts_us"], dtype=np.int64)
    order = np.lexsort((ts_us, code))
    pose = np.empty((order.shape[0], 3))
    controls = np.empty((order.shape[0], 2))
    for k, c in enumerate(POSE):
        pose[:, k] = np.asarray(data[c], dtype=np.float64)[order]
    for k, c in enumerate(("v", "omega")):
        controls[:, k] = np.ma.filled(np.ma.asarray(data[c], dtype=np.float64), np.nan)[order]
    return code[order], ts_us[order], pose, controls


@dataclass(frozen=True)
class DaySpec:
    """What resampling day ``day`` reads: the raw files of D-1, D and D+1, the padded window
    ``[t0_us, t1_us)`` (epoch microseconds) and the robots with records in it (sorted)."""

    day: dt.date
    files: tuple[str, ...]
    t0_us: int
    t1_us: int
    robots: tuple[str, ...]

    @property
    def day0_us(self) -> int:
        """The day's UTC midnight [epoch microseconds]."""
        return _day_start_us(self.day)

    def chunks(self) -> list[tuple[str, ...]]:
        """The robots in reads of :data:`ROBOTS_PER_CHUNK`, in order."""
        return [self.robots[c0 : c0 + ROBOTS_PER_CHUNK] for c0 in range(0, len(self.robots), ROBOTS_PER_CHUNK)]


def day_spec(con, raw_days: dict[dt.date, list[Path]], day: dt.date, config: DatasetConfig) -> DaySpec:
    """The :class:`DaySpec` of ``day`` (one DuckDB query for its robots)."""
    day0_us = _day_start_us(day)
    files = [str(p) for p in _neighbour_files(raw_days, day)]
    t0_us, t1_us = day0_us - config.edge_pad_s * US, day0_us + (DAY_S + config.edge_pad_s) * US
    robots = [
        r[0]
        for r in con.execute(load_sql("resample_robots"), {"files": files, "t0_us": t0_us, "t1_us": t1_us}).fetchall()
    ]
    return DaySpec(day, tuple(files), t0_us, t1_us, tuple(robots))


@dataclass
class ChunkResult:
    """One robot chunk of a day, resampled and validated, ready to be written.

    Attributes:
        table: the chunk's rows (:data:`schemas.poses_1hz.SCHEMA`), sorted by ``robot_id, ts``.
        counts: the chunk's counts (``output_rows`` is left to the writer).
        pieces: per piece of ``table``, in row order: ``(robot, first row, rows, first record
            epoch-us, last record epoch-us)``; the record times bound the segment the piece was
            splined from (what the carry rule reads).
    """

    table: pa.Table
    counts: DayCounts
    pieces: list[tuple[str, int, int, int, int]]


def resample_chunk(
    con, spec: DaySpec, chunk: tuple[str, ...], config: DatasetConfig, carry: dict[str, tuple[int, int]]
) -> ChunkResult:
    """Read, resample and validate the robots ``chunk`` of ``spec.day``.

    ``carry``: robot -> (last sample epoch-us, segment_id) of the previous day (:func:`previous_day_carry`);
    an empty dict gives every segment its own id (the worker processes' case, whose ids the
    writer then carries with :func:`pincode.data.resample_pool.apply_carry`).

    Raises:
        DataError: the chunk breaks :class:`schemas.poses_1hz.Poses1Hz` (nothing is published).
    """
    data = con.sql(
        load_sql("resample_read_poses"),
        params={
            "files": list(spec.files),
            "t0_us": spec.t0_us,
            "t1_us": spec.t1_us,
            "robots": list(chunk),
            "r0": chunk[0],
            "r1": chunk[-1],
        },
    ).fetchnumpy()
    code, ts_us, pose, controls = _sorted_records(data)
    bounds = np.flatnonzero(np.r_[True, code[1:] != code[:-1], True]) if code.size else np.array([0])
    counts = DayCounts()
    names, pieces = [], []
    for a, b in zip(bounds[:-1], bounds[1:]):
        name = chunk[int(code[a])]
        names.append(name)
        pieces.append(
            _resample_robot(ts_us[a:b], pose[a:b], controls[a:b], spec.day0_us, config, carry.get(name), counts)
        )
        if pieces[-1]:
            counts.robots.add(name)
    table = _chunk_table(names, pieces)
    if table.num_rows:
        try:
            Poses1Hz.validate(table, lazy=True)
        except pandera.errors.SchemaErrors as exc:
            raise DataError(
                f"poses_1hz date={spec.day}: robots {chunk[0]} .. {chunk[-1]} break the schema "
                f"(nothing published): {exc}"
            ) from exc
    layout, row = [], 0
    for name, robot_pieces in zip(names, pieces):
        for grid_s, _values, _segment_id, _derived, first_us, last_us in robot_pieces:
            layout.append((name, row, int(grid_s.shape[0]), first_us, last_us))
            row += int(grid_s.shape[0])
    return ChunkResult(table, counts, layout)


def write_day(lake: Path, day: dt.date, fingerprint: str, results: Iterable[ChunkResult]) -> DayCounts:
    """Write the chunks ``results`` (in order, one Parquet write each) as ``poses_1hz/date=day``:
    staged in a hidden folder, with the ``_source.json`` sidecar, swapped in atomically.

    ``results`` is consumed lazily, so a generator that resamples each chunk keeps one chunk in
    memory. Returns the day's counts.
    """
    final = day_dir(lake, "poses_1hz", day)
    for stale in final.parent.glob(f"{TMP_PREFIX}{final.name}.*"):  # left by a killed run (one writer per lake)
        shutil.rmtree(stale, ignore_errors=True)
    stage = final.with_name(f"{TMP_PREFIX}{final.name}.{uuid.uuid4().hex[:8]}")
    stage.mkdir(parents=True)
    counts = DayCounts()
    try:
        with pq.ParquetWriter(stage / PART, SCHEMA, compression="zstd") as writer:
            for result in results:
                counts.add(result.counts)
                if result.table.num_rows:
                    writer.write_table(result.table)
                    counts.output_rows += result.table.num_rows
        out = stage / PART
        sidecar = {
            "fingerprint": fingerprint,
            "day": day.isoformat(),
            "output": {"file": PART, "size": out.stat().st_size, "sha256": sha256_file(out)},
            "rows": counts.output_rows,
            "robots": len(counts.robots),
            "segments": counts.segments,
            "derived_rows": counts.derived_rows,
        }
        write_text_atomic(stage / SIDECAR, json.dumps(sidecar, indent=1, sort_keys=True))
        replace_dir_atomic(stage, final)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
    return counts


def resample_day(
    con, lake: Path, raw_days: dict[dt.date, list[Path]], day: dt.date, config: DatasetConfig, fingerprint: str
) -> DayCounts:
    """Resample one day in this process and publish ``poses_1hz/date=day`` atomically; returns its counts."""
    spec = day_spec(con, raw_days, day, config)
    carry = previous_day_carry(con, lake, day)
    chunks = (resample_chunk(con, spec, chunk, config, carry) for chunk in spec.chunks())  # one at a time
    return write_day(lake, day, fingerprint, chunks)


def is_unchanged(lake: Path, day: dt.date, fingerprint: str) -> bool:
    """Whether ``poses_1hz/date=day`` is published with inputs of this ``fingerprint`` (skip it)."""
    folder = day_dir(lake, "poses_1hz", day)
    existing = _read_sidecar(folder)
    return existing is not None and existing.get("fingerprint") == fingerprint and (folder / PART).is_file()

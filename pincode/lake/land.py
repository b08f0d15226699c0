"""Landing one source file: read it in chunks, apply the row rules, write its rows per day.

Every row of the file ends up in exactly one place: a per-day *landed fragment* (rows that passed
the row rules have ``rule`` null; rows that broke one carry it), or the file's *undated
quarantine* (rows whose timestamp is unusable, so their day is unknown). Key rules (duplicates)
need all of a day's files and are applied when the day is published (:mod:`pincode.lake.publish`).
A file that cannot be read, or whose units are wrong (:mod:`pincode.lake.units`, judged once the
whole file is read), is rejected whole (:class:`~pincode.lake.read.FileRejected`), and any fragment
already written for it is discarded with its staging folder.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import logging
import time
from collections import Counter
from pathlib import Path
from typing import TypedDict

import numpy as np
import pandas as pd
import pandera.pandas as pandera
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from pincode.core.channels import SERIES
from pincode.core.faults import fault_point
from pincode.lake import layout
from pincode.lake.config import IngestConfig
from pincode.lake.parse import parse_chunk, raw_text
from pincode.lake.read import FileRejected, open_source
from pincode.lake.sources import SourceFile
from pincode.lake.units import UnitEvidence, verdict
from pincode.schemas.quarantine import LANDED_SCHEMA
from pincode.schemas.quarantine import SCHEMA as QUARANTINE_SCHEMA
from pincode.schemas.raw_log import ROW_RULES, SAMPLE_ROWS, TS_RULES, raw_log_schema, raw_log_suspects

log = logging.getLogger("pincode.lake")

_PRIORITY = {name: i for i, name in enumerate(ROW_RULES)}
_NULL_RULE = {"robot_id": "missing_robot_id", "ts": "ts_unparseable"}


class _RowLimits(TypedDict):
    """The keyword arguments that :func:`raw_log_schema` and :func:`raw_log_suspects` share."""

    site_bounds_m: tuple[float, ...]
    max_abs_v_mps: float
    max_abs_omega_radps: float
    ts_min: dt.datetime
    ts_future: dt.datetime
    declared: tuple[dt.datetime, dt.datetime] | None


@dataclasses.dataclass
class Landed:
    """What landing one file produced (fragments are in ``folder`` until committed)."""

    src: SourceFile
    sha256: str
    folder: Path
    """Staging folder: ``date=YYYY-MM-DD.parquet`` per day, ``undated.parquet`` if any."""
    rows_in: int = 0
    day_rows: dict[dt.date, int] = dataclasses.field(default_factory=dict)
    """Rows landed per day (passed or not)."""
    undated_rows: int = 0
    rules: Counter = dataclasses.field(default_factory=Counter)
    """Row-rule counts (and the file rule, with count 1 row, when rejected whole)."""
    rejected: tuple[str, str] | None = None
    """``(rule, detail)`` when the whole file was rejected."""
    extra_columns: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    """Unit-check evidence that did not reject the file (:func:`pincode.lake.units.verdict`)."""
    first_ts: dt.datetime | None = None
    last_ts: dt.datetime | None = None
    seconds: dict[str, float] = dataclasses.field(default_factory=lambda: {"read": 0.0, "validate": 0.0, "land": 0.0})

    @property
    def rows_quarantined(self) -> int:
        """Rows broken by a row rule (0 for a file rejected whole: its rows were never counted)."""
        return 0 if self.rejected else sum(self.rules.values())


def accepted_range(
    src: SourceFile, run: tuple[dt.datetime | None, dt.datetime | None], slack_s: float
) -> tuple[dt.datetime, dt.datetime] | None:
    """The ``[start, end)`` a file's rows must fall in: its declared range, else the run's, widened by the slack."""
    declared = src.declared
    if declared is None and run[0] is not None and run[1] is not None:
        declared = (run[0], run[1])
    if declared is None:
        return None
    slack = dt.timedelta(seconds=slack_s)
    return declared[0] - slack, declared[1] + slack


def row_rules(
    frame: pd.DataFrame,
    schema: pandera.DataFrameSchema,
    rule: np.ndarray,
    detail: np.ndarray,
    suspects: np.ndarray | None = None,
) -> None:
    """Validate ``frame`` against ``schema`` and mark each failing row's highest-priority rule in place.

    ``suspects`` (``(n,)`` bool, from :func:`schemas.raw_log.raw_log_suspects`): only those rows and a
    sample of :data:`schemas.raw_log.SAMPLE_ROWS` are given to pandera; every other row passes every
    check, so the marks are the same as validating the whole frame, at a fraction of the cost.
    """
    if suspects is not None:
        sample = np.zeros(len(frame), dtype=bool)
        sample[:SAMPLE_ROWS] = True
        frame = frame.iloc[np.flatnonzero(suspects | sample)]
    try:
        schema.validate(frame, lazy=True)
        return
    except pandera.errors.SchemaErrors as exc:
        every_case = exc.failure_cases
    cases = every_case[every_case["index"].notna()]
    if len(cases) == 0:  # a frame-level failure (a dtype): a parsing bug, not bad data
        raise RuntimeError(f"raw log schema failed without row failures: {every_case.head()}")
    checks = cases["check"].astype(str)
    columns = cases["column"].astype(str)
    names = np.where(checks == "not_nullable", columns.map(_NULL_RULE).fillna("not_finite"), checks)
    value = cases["failure_case"].astype(str)
    text = np.where(checks == "not_nullable", columns + " is null or NaN", columns + "=" + value + " (" + names + ")")
    found = pd.DataFrame({"index": cases["index"].astype(np.int64).to_numpy(), "rule": names, "detail": text})
    existing = pd.Series(rule).map(_PRIORITY)
    found["priority"] = found["rule"].map(_PRIORITY).fillna(len(_PRIORITY))
    best = found.sort_values(["index", "priority"], kind="stable").drop_duplicates("index")
    idx = best["index"].to_numpy()
    better = existing.iloc[idx].isna().to_numpy() | (best["priority"].to_numpy() < existing.iloc[idx].to_numpy())
    rule[idx[better]] = best["rule"].to_numpy()[better]
    detail[idx[better]] = best["detail"].to_numpy()[better]


def _table(
    frame: pd.DataFrame, rule: np.ndarray, detail: np.ndarray, raw: pa.Array, src: SourceFile, sha256: str, run_id: str
) -> pa.Table:
    n = len(frame)
    return pa.table(
        {
            "rule": pa.array(rule, type=pa.string()),
            "detail": pa.array(detail, type=pa.string()),
            "source_file": pa.repeat(pa.scalar(str(src.path), pa.string()), n),
            "sha256": pa.repeat(pa.scalar(sha256, pa.string()), n),
            "run_id": pa.repeat(pa.scalar(run_id, pa.string()), n),
            "file_row": pa.array(frame["file_row"].to_numpy(), type=pa.int64()),
            "robot_id": pa.array(frame["robot_id"], type=pa.string(), from_pandas=True),
            "ts": pa.array(frame["ts"], type=pa.timestamp("us", tz="UTC"), from_pandas=True),
            **{c: pa.array(frame[c].to_numpy(), type=pa.float64(), from_pandas=True) for c in SERIES},
            "raw": raw,
        },
        schema=LANDED_SCHEMA,
    )


def land_file(
    src: SourceFile,
    sha256: str,
    config: IngestConfig,
    run_id: str,
    folder: Path,
    run_range: tuple[dt.datetime | None, dt.datetime | None],
    now: dt.datetime,
) -> Landed:
    """Read, type and row-validate ``src``, writing its rows per day into ``folder``.

    Never raises for bad data: a rejected file comes back with ``rejected`` set and an
    ``undated.parquet`` holding one quarantine row naming the rule.
    """
    folder.mkdir(parents=True, exist_ok=True)
    result = Landed(src=src, sha256=sha256, folder=folder)
    accepted = accepted_range(src, run_range, config.declared_range_slack_s)
    limits = _RowLimits(
        site_bounds_m=config.site_bounds_m,
        max_abs_v_mps=config.max_abs_v_mps,
        max_abs_omega_radps=config.max_abs_omega_radps,
        ts_min=config.min_timestamp,
        ts_future=now + dt.timedelta(seconds=config.future_slack_s),
        declared=accepted,
    )
    schema = raw_log_schema(**limits)
    writers: dict[dt.date, pq.ParquetWriter] = {}
    undated: list[pa.Table] = []
    try:
        clock = time.perf_counter()
        opened = open_source(src, config.chunk_rows, config.columns)
        result.extra_columns = opened.extra
        evidence = UnitEvidence()
        for table in opened.chunks:
            parsed = parse_chunk(table, result.rows_in)
            result.rows_in += table.num_rows
            fault_point("lake.land.read")
            now_t = time.perf_counter()
            result.seconds["read"] += now_t - clock
            clock = now_t
            frame, rule, detail = parsed.frame, parsed.rule, parsed.detail
            row_rules(frame, schema, rule, detail, raw_log_suspects(frame, **limits))
            if config.unit_checks:
                evidence.add(
                    frame, parsed.theta_raw, parsed.ts_number, config.max_abs_v_mps, config.max_abs_omega_radps
                )
            fault_point("lake.land.validate")
            now_t = time.perf_counter()
            result.seconds["validate"] += now_t - clock
            clock = now_t
            _write_chunk(result, table, frame, rule, detail, writers, undated, run_id)
            fault_point("lake.land.write")
            now_t = time.perf_counter()
            result.seconds["land"] += now_t - clock
            clock = now_t
        if result.rows_in == 0:
            raise FileRejected("file_empty", "the file has no data rows")
        if config.unit_checks:
            judged = verdict(evidence, config.max_abs_v_mps, config.max_abs_omega_radps)
            result.warnings = judged.warnings
            if judged.rejected is not None:
                raise FileRejected(*judged.rejected)
    except FileRejected as exc:
        for writer in writers.values():
            writer.close()
        for path in folder.glob("*.parquet"):
            path.unlink()
        writers.clear()
        result.day_rows.clear()
        result.rules.clear()
        result.undated_rows = 1
        result.rejected = (exc.rule, exc.detail)
        result.rules[exc.rule] = 1
        result.rows_in = 0  # nothing of a rejected file is ingested; its row count is unknown
        result.first_ts = result.last_ts = None
        undated = [_file_row(src, sha256, run_id, exc.rule, exc.detail)]
    finally:
        for writer in writers.values():
            writer.close()
    if undated:
        table = pa.concat_tables(undated)
        pq.write_table(table, folder / "undated.parquet", compression="zstd")
        fault_point("lake.land.undated")
    return result


US_PER_DAY = 86_400_000_000


def _write_chunk(
    result: Landed,
    table: pa.Table,
    frame: pd.DataFrame,
    rule: np.ndarray,
    detail: np.ndarray,
    writers: dict[dt.date, pq.ParquetWriter],
    undated: list[pa.Table],
    run_id: str,
) -> None:
    """Append one validated chunk to the per-day fragments (and its undated rows to ``undated``)."""
    bad_rows = np.flatnonzero(~pd.isna(rule))
    raw = pa.nulls(len(frame), pa.string())
    no_day = frame["ts"].isna().to_numpy().copy()
    if len(bad_rows):
        result.rules.update(Counter(rule[bad_rows].tolist()))
        full = np.full(len(frame), None, dtype=object)
        full[bad_rows] = raw_text(table, bad_rows).to_numpy(zero_copy_only=False)
        raw = pa.array(full, type=pa.string())
        no_day[bad_rows[np.isin(rule[bad_rows].astype(str), sorted(TS_RULES))]] = True
    landed = _table(frame, rule, detail, raw, result.src, result.sha256, run_id)
    if no_day.any():
        undated.append(landed.filter(pa.array(no_day)))
        result.undated_rows += int(no_day.sum())
        landed = landed.filter(pa.array(~no_day))
    if landed.num_rows == 0:
        return
    micros = pc.cast(landed["ts"], pa.int64()).to_numpy()
    lo, hi = landed["ts"][int(np.argmin(micros))].as_py(), landed["ts"][int(np.argmax(micros))].as_py()
    result.first_ts = min(filter(None, [result.first_ts, lo]))
    result.last_ts = max(filter(None, [result.last_ts, hi]))
    day_index = micros // US_PER_DAY
    for index in np.unique(day_index):
        day = dt.date(1970, 1, 1) + dt.timedelta(days=int(index))
        piece = (
            landed.filter(pa.array(day_index == index))
            if len(day_index) and day_index.min() != day_index.max()
            else landed
        )
        if day not in writers:
            writers[day] = pq.ParquetWriter(
                result.folder / f"{layout.day_name(day)}.parquet", LANDED_SCHEMA, compression="lz4"
            )  # internal and re-read once: speed over size
        writers[day].write_table(piece)
        result.day_rows[day] = result.day_rows.get(day, 0) + piece.num_rows


def _file_row(src: SourceFile, sha256: str, run_id: str, rule: str, detail: str) -> pa.Table:
    """The one undated row that records a file rejected whole (schema: the landed fragment's)."""
    row: dict[str, list[str | None]] = {name: [None] for name in LANDED_SCHEMA.names}
    row.update(rule=[rule], detail=[detail], source_file=[str(src.path)], sha256=[sha256], run_id=[run_id])
    return pa.table(row, schema=LANDED_SCHEMA)


def undated_quarantine(landed_undated: pa.Table) -> pa.Table:
    """A landed-schema table of undated rows as quarantine rows (``date`` null, ``action`` quarantined)."""
    n = landed_undated.num_rows
    columns = {"date": pa.nulls(n, pa.date32()), "action": pa.array(["quarantined"] * n, type=pa.string())}
    columns.update({name: landed_undated[name] for name in LANDED_SCHEMA.names})
    return pa.table(columns, schema=QUARANTINE_SCHEMA)

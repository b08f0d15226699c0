"""Ingest of the optional ``plans`` table: plan waypoints with their planned and issued instants.

A plan source is a folder (or glob) of Parquet, CSV or CSV.gz files with the columns of
:class:`schemas.plans.Plans` (``robot_id, x, y, theta, planned_ts, issued_ts``; ``task_id``,
``waypoint`` and ``kind`` are kept when present, other columns are dropped). Timestamps are
Parquet timestamps (naive ones are UTC), ISO-8601 text or epoch seconds, as for poses.

Each file is validated on its own (pandera, lazily, every rule at once): a row that breaks a rule
goes to ``LAKE/quarantine_plans/date=YYYY-MM-DD/part-<stem>.parquet`` (the day of its planned
arrival, ``undated`` when that is unreadable) with the rule, the source file and the run id; the
kept rows go to ``LAKE/plans/date=YYYY-MM-DD/part-<stem>.parquet``, one file per source file and
day, written atomically. Re-ingesting a file leaves its parts untouched when their bytes would not
change (nothing downstream sees a change); a changed file replaces its parts. A file without a
required column (``issued_ts`` above all: without it nobody can tell what was known when) is
quarantined whole, with the missing columns named, and the other files still go in.
"""

from __future__ import annotations

import datetime as dt
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pandera.errors
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from pincode.core.atomic import atomic_path
from pincode.core.errors import DataError
from pincode.lake import layout
from pincode.schemas.plans import PLAN_REQUIRED, PLAN_ROW_RULES, Plans

PLANS = "plans"
QUARANTINE_PLANS = "quarantine_plans"
OPTIONAL = ("task_id", "waypoint", "kind")
SCHEMA = pa.schema(
    [
        ("robot_id", pa.string()),
        ("task_id", pa.int64()),
        ("waypoint", pa.int64()),
        ("x", pa.float64()),
        ("y", pa.float64()),
        ("theta", pa.float64()),
        ("planned_ts", pa.timestamp("us", tz="UTC")),
        ("issued_ts", pa.timestamp("us", tz="UTC")),
        ("kind", pa.string()),
        ("source_file", pa.string()),
    ]
)
"""The Arrow schema of a published ``plans`` part (the ``date`` is the folder name)."""


@dataclass
class PlanIngestResult:
    """What :func:`ingest_plans` did.

    Attributes:
        files: plan files read.
        rows_kept: rows published under ``LAKE/plans``.
        rows_quarantined: rule -> rows quarantined (``missing_columns`` counts whole files' rows).
        days: days with a published part.
        refused: file -> reason, for files quarantined whole.
    """

    files: int = 0
    rows_kept: int = 0
    rows_quarantined: dict[str, int] = field(default_factory=dict)
    days: list[str] = field(default_factory=list)
    refused: dict[str, str] = field(default_factory=dict)

    def summary(self) -> str:
        """One line for the operator."""
        bad = ", ".join(f"{k} {v}" for k, v in self.rows_quarantined.items()) or "none"
        return (
            f"plans: {self.files} file(s), {self.rows_kept:,} waypoints kept on {len(self.days)} day(s), "
            f"quarantined: {bad}" + (f"; refused files: {self.refused}" if self.refused else "")
        )


def plan_files(source: str | Path) -> list[Path]:
    """The plan files of a folder or glob (Parquet, CSV, CSV.gz), sorted; hidden names skipped."""
    src = Path(source)
    if src.is_dir():
        files = [p for p in src.rglob("*") if p.is_file()]
    else:
        files = [Path(p) for p in sorted(src.parent.glob(src.name))]
    keep = [p for p in files if not p.name.startswith(".") and p.name.endswith((".parquet", ".csv", ".csv.gz"))]
    return sorted(keep)


def _read(path: Path) -> pa.Table:
    if path.name.endswith(".parquet"):
        return pq.read_table(path)
    return pacsv.read_csv(path, convert_options=pacsv.ConvertOptions(strings_can_be_null=True))


def _timestamps(column: pa.ChunkedArray) -> pd.Series:
    """UTC microsecond timestamps (NaT where unreadable) from timestamps, ISO text or epoch seconds."""
    if pa.types.is_timestamp(column.type):
        values = pd.Series(column.to_pandas())
        values = values.dt.tz_localize("UTC") if values.dt.tz is None else values.dt.tz_convert("UTC")
        return values.astype("datetime64[us, UTC]")
    raw = pd.Series(column.to_pandas())
    numbers = pd.to_numeric(raw, errors="coerce")
    as_epoch = pd.to_datetime(numbers, unit="s", utc=True, errors="coerce")
    as_text = pd.to_datetime(raw.where(numbers.isna()), utc=True, errors="coerce", format="ISO8601")
    return as_epoch.fillna(as_text).astype("datetime64[us, UTC]")


def _frame(table: pa.Table) -> tuple[pd.DataFrame, np.ndarray]:
    """Typed frame with the :class:`Plans` columns plus the optional ones, and the parse rule per row."""
    n = table.num_rows
    rule = np.full(n, None, dtype=object)
    out = pd.DataFrame({"file_row": np.arange(n, dtype=np.int64)})
    out["robot_id"] = (
        pd.Series(table.column("robot_id").to_pandas())
        .astype(str)
        .where(pd.Series(table.column("robot_id").to_pandas()).notna(), "")
    )
    for c in ("x", "y", "theta"):
        out[c] = pd.to_numeric(pd.Series(table.column(c).to_pandas()), errors="coerce").astype(np.float64)
    for c in ("planned_ts", "issued_ts"):
        out[c] = _timestamps(table.column(c))
        bad = out[c].isna().to_numpy()
        rule[bad & pd.isna(rule)] = "ts_unparseable"
    for c in OPTIONAL:
        if c in table.column_names:
            values = pd.Series(table.column(c).to_pandas())
            out[c] = values.astype(str) if c == "kind" else pd.to_numeric(values, errors="coerce").astype("Int64")
        else:
            out[c] = pd.Series([None] * n, dtype=object if c == "kind" else "Int64")
    return out, rule


def _rules(frame: pd.DataFrame, rule: np.ndarray) -> np.ndarray:
    """Fill ``rule`` with the first :data:`PLAN_ROW_RULES` rule each row breaks (pandera, lazily)."""
    ok = pd.isna(rule)
    checked = frame[ok]
    if checked.empty:
        return rule
    try:
        Plans.validate(checked[["file_row", "robot_id", "x", "y", "theta", "planned_ts", "issued_ts"]], lazy=True)
    except pandera.errors.SchemaErrors as exc:
        cases = exc.failure_cases
        rank = {name: i for i, name in enumerate(PLAN_ROW_RULES)}
        first: dict[int, str] = {}
        null_rule = {"robot_id": "missing_robot_id", "planned_ts": "ts_unparseable", "issued_ts": "ts_unparseable"}
        for check, column, index in zip(cases["check"].astype(str), cases["column"], cases["index"]):
            if check == "not_nullable":  # a null value: the rule of its column
                check = null_rule.get(str(column), "not_finite")
            if index is None or pd.isna(index) or check not in rank:
                continue
            pos = int(index)  # the frame has a RangeIndex: the label is the position
            if pos not in first or rank[check] < rank[first[pos]]:
                first[pos] = check
        for pos, name in first.items():
            rule[pos] = name
    return rule


def _day_of(ts: pd.Series) -> np.ndarray:
    return np.array([t.date().isoformat() if pd.notna(t) else "undated" for t in ts], dtype=object)


def _write(lake: Path, table_name: str, day: str, stem: str, frame: pd.DataFrame, schema: pa.Schema) -> None:
    """Write one part atomically, unless the file already holds exactly these bytes (a re-ingest: left
    untouched, so nothing downstream sees a change)."""
    folder = lake / table_name / (layout.day_name(dt.date.fromisoformat(day)) if day != "undated" else "undated")
    folder.mkdir(parents=True, exist_ok=True)
    sink = pa.BufferOutputStream()
    pq.write_table(pa.Table.from_pandas(frame, schema=schema, preserve_index=False), sink)
    data = sink.getvalue().to_pybytes()
    target = folder / f"part-{stem}.parquet"
    if target.is_file() and target.stat().st_size == len(data) and target.read_bytes() == data:
        return
    with atomic_path(target) as tmp:
        Path(tmp).write_bytes(data)


def _stem(path: Path) -> str:
    name = path.name
    for suffix in (".csv.gz", ".parquet", ".csv"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def ingest_sources(source: str | Path, plans: str | None = None) -> tuple[str, Path | None]:
    """Where an ingest of ``source`` reads: ``(pose source, plan folder or None)``.

    ``plans``: a folder or glob of plan files; ``None`` or ``""`` the default; ``"none"`` no plans. By
    default a simulator's output folder ``OUT`` (children ``poses`` and ``plans``) is read as ``OUT/poses``
    and ``OUT/plans``, so no plan file is read as a pose file (and quarantined as one without pose columns);
    any other ``source`` is read as given, with its sibling ``plans`` folder when it exists
    (:func:`sibling_plans`: the simulator's ``OUT/poses`` -> ``OUT/plans``).
    """
    path = Path(source)
    poses, folder = path / "poses", path / PLANS
    simulator_out = path.is_dir() and poses.is_dir() and folder.is_dir()
    pose_source = str(poses) if simulator_out else str(source)
    if plans == "none":
        return pose_source, None
    if plans:
        return pose_source, Path(plans)
    return pose_source, folder if simulator_out else sibling_plans(source)


def sibling_plans(source: str | Path) -> Path | None:
    """The plan folder beside a pose folder (the simulator's ``OUT/poses`` -> ``OUT/plans``), when it exists."""
    path = Path(source)
    sibling = (path if path.is_dir() else path.parent).parent / PLANS
    return sibling if sibling.is_dir() and sibling.resolve() != path.resolve() else None


def ingest_plans(
    source: str | Path,
    lake: str | Path,
    run_id: str | None = None,
    start: dt.date | None = None,
    end: dt.date | None = None,
) -> PlanIngestResult:
    """Validate the plan files of ``source`` into ``lake`` (module docstring).

    ``start``/``end`` (inclusive UTC days): files whose name declares a day or month outside them
    are not read (as for poses); undeclared files always are.

    Raises:
        DataError: ``source`` holds no plan file.
    """
    from pincode.lake.sources import declared_range, overlaps

    lake, run_id = Path(lake), run_id or uuid.uuid4().hex[:12]
    files = plan_files(source)
    if not files:
        raise DataError(f"plans: no .parquet, .csv or .csv.gz file in {source}")
    lo = None if start is None else dt.datetime(start.year, start.month, start.day, tzinfo=dt.timezone.utc)
    hi = None if end is None else dt.datetime(end.year, end.month, end.day, tzinfo=dt.timezone.utc)
    hi = None if hi is None else hi + dt.timedelta(days=1)
    files = [f for f in files if overlaps(declared_range(f.name), lo, hi)]
    result = PlanIngestResult(files=len(files))
    days: set[str] = set()
    quarantine_schema = pa.schema([*SCHEMA, ("rule", pa.string()), ("run_id", pa.string())])
    for path in files:
        try:
            table = _read(path)
        except (pa.ArrowInvalid, OSError) as exc:
            result.refused[str(path)] = f"unreadable: {exc}"
            continue
        missing = [c for c in PLAN_REQUIRED if c not in table.column_names]
        if missing:
            result.refused[str(path)] = f"missing column(s) {', '.join(missing)}"
            result.rows_quarantined["missing_columns"] = (
                result.rows_quarantined.get("missing_columns", 0) + table.num_rows
            )
            continue
        frame, rule = _frame(table)
        rule = _rules(frame, rule)
        frame["source_file"] = str(path)
        frame["_day"] = _day_of(frame["planned_ts"])
        cols = [f.name for f in SCHEMA]
        bad = ~pd.isna(rule)
        for name in PLAN_ROW_RULES:
            count = int((rule == name).sum())
            if count:
                result.rows_quarantined[name] = result.rows_quarantined.get(name, 0) + count
        stem = _stem(path)
        kept = frame[~bad]
        for day, part in kept.groupby("_day", sort=True):
            _write(lake, PLANS, str(day), stem, part[cols].sort_values(["robot_id", "planned_ts"]), SCHEMA)
            days.add(str(day))
        rejected = frame[bad].assign(rule=rule[bad].astype(str), run_id=run_id)
        for day, part in rejected.groupby("_day", sort=True):
            _write(lake, QUARANTINE_PLANS, str(day), stem, part[[*cols, "rule", "run_id"]], quarantine_schema)
        result.rows_kept += len(kept)
    result.days = sorted(days)
    return result


def read_lake_plans(lake: str | Path, first_day: dt.date, last_day: dt.date) -> pd.DataFrame:
    """The lake's plan waypoints planned on ``first_day .. last_day``: ``robot_id, x, y, theta,
    planned_s, issued_s`` (epoch seconds, float64) and ``kind`` (string, None where the source gave
    none), sorted by robot and planned time; empty when the lake has no plans."""
    root = Path(lake) / PLANS
    files = []
    day = first_day
    while day <= last_day:
        folder = root / layout.day_name(day)
        if folder.is_dir():
            files += sorted(p for p in folder.glob("part-*.parquet"))
        day += dt.timedelta(days=1)
    columns = ["robot_id", "x", "y", "theta", "planned_s", "issued_s", "kind"]
    if not files:
        return pd.DataFrame({c: pd.Series(dtype=object if c in ("robot_id", "kind") else np.float64) for c in columns})
    table = pq.read_table(files, columns=["robot_id", "x", "y", "theta", "planned_ts", "issued_ts", "kind"])
    frame = table.to_pandas()
    epoch = pd.Timestamp(0, tz="UTC")
    frame["planned_s"] = (frame.pop("planned_ts") - epoch).dt.total_seconds()
    frame["issued_s"] = (frame.pop("issued_ts") - epoch).dt.total_seconds()
    frame["robot_id"] = frame["robot_id"].astype(str)
    return frame.sort_values(["robot_id", "planned_s", "issued_s"], kind="stable").reset_index(drop=True)[columns]


def has_plans(lake: str | Path) -> bool:
    """True when the lake holds at least one published plan part."""
    root = Path(lake) / PLANS
    return root.is_dir() and any(root.glob(f"{layout.DAY_GLOB}/part-*.parquet"))

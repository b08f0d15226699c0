"""Typing one chunk of a source file: text or numbers in, ``schemas.raw_log.RawLog`` columns out.

Vectorised over the chunk: a column is cast in one Arrow call when every value converts; only when
one does not is the column converted value by value in pandas, and the rows that fail are marked
(``not_numeric``, ``ts_unparseable``) instead of failing the file. ``ts`` accepts Parquet
timestamps (naive ones are taken as UTC), ISO-8601 text, and epoch seconds (numbers or text).
``theta`` is wrapped to (-pi, pi].
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc

from pincode.core.angles import wrap_angle
from pincode.core.channels import SERIES

NUMERIC = SERIES
#: |epoch seconds| beyond this cannot be a timestamp in microseconds (int64 overflow, year ~292000).
MAX_EPOCH_S = 9.0e12


@dataclasses.dataclass
class ParsedChunk:
    """A typed chunk: ``frame`` has the :class:`schemas.raw_log.RawLog` columns; rule arrays align with it."""

    frame: pd.DataFrame
    """Columns ``file_row, robot_id, ts, x, y, theta, v, omega``; unparsed values are null."""
    rule: np.ndarray
    """Object array: the parse rule each row broke, or None."""
    detail: np.ndarray
    """Object array: a reason for each marked row, or None."""
    theta_raw: np.ndarray
    """float64 headings as read, before wrapping [rad if the source is right; NaN: unparsed]."""
    ts_number: np.ndarray
    """float64 epoch values of a ``ts`` given as numbers, as read [s if the source is right]; NaN where
    ``ts`` was a timestamp, ISO-8601 text or missing (what :mod:`pincode.lake.units` checks the unit of)."""


def _mark(rule: np.ndarray, detail: np.ndarray, mask: np.ndarray, name: str, text: str) -> None:
    fresh = mask & pd.isna(rule)
    rule[fresh] = name
    detail[fresh] = text


def _numeric(column: pa.ChunkedArray, name: str, rule: np.ndarray, detail: np.ndarray) -> np.ndarray:
    """float64 values of ``column``; text that is not a number is marked ``not_numeric``."""
    if pa.types.is_floating(column.type) or pa.types.is_integer(column.type) or pa.types.is_decimal(column.type):
        return pc.cast(column, pa.float64()).to_numpy(zero_copy_only=False).astype(np.float64, copy=False)
    if pa.types.is_null(column.type):
        return np.full(len(column), np.nan)
    text = pc.cast(column, pa.string()) if not pa.types.is_string(column.type) else column
    text = pc.utf8_trim_whitespace(text)
    try:
        return pc.cast(text, pa.float64()).to_numpy(zero_copy_only=False).astype(np.float64, copy=False)
    except pa.ArrowInvalid:
        pass
    series = pd.Series(text.to_numpy(zero_copy_only=False), dtype=object)
    values = pd.to_numeric(series, errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
    bad = series.notna().to_numpy() & np.isnan(values) & ~series.str.lower().isin(["nan", "-nan", "+nan"]).to_numpy()
    _mark(rule, detail, bad, "not_numeric", f"{name} is not a number")
    return values


def _epoch_seconds(seconds: np.ndarray, rule: np.ndarray, detail: np.ndarray) -> pd.Series:
    """Epoch seconds to UTC microsecond timestamps; values that overflow are marked ``ts_unparseable``."""
    finite = np.isfinite(seconds) & (np.abs(seconds) < MAX_EPOCH_S)
    _mark(rule, detail, ~finite & ~np.isnan(seconds), "ts_unparseable", "ts is not a representable epoch-seconds value")
    micros = np.where(finite, np.round(np.where(finite, seconds, 0) * 1e6), 0).astype(np.int64)
    ts = pd.Series(pd.to_datetime(micros, unit="us", utc=True)).astype("datetime64[us, UTC]")
    ts[~finite] = pd.NaT
    return ts


def _timestamps(column: pa.ChunkedArray, rule: np.ndarray, detail: np.ndarray) -> tuple[pd.Series, np.ndarray]:
    """UTC microsecond timestamps from a Parquet timestamp, ISO-8601 text or epoch seconds, and the
    epoch numbers as given (NaN where a value was not a number)."""
    none = np.full(len(column), np.nan)
    if pa.types.is_timestamp(column.type):
        typed = column if column.type.tz is not None else pc.assume_timezone(column, "UTC")
        ts = pd.Series(pc.cast(typed, pa.timestamp("us", tz="UTC")).to_pandas()).astype("datetime64[us, UTC]")
        return ts, none
    if pa.types.is_date(column.type):
        ts = pd.Series(pc.cast(pc.cast(column, pa.timestamp("us")), pa.timestamp("us")).to_pandas()).dt.tz_localize(
            "UTC"
        )
        return ts, none
    if pa.types.is_integer(column.type) or pa.types.is_floating(column.type):
        numbers = pc.cast(column, pa.float64()).to_numpy(zero_copy_only=False).astype(np.float64, copy=False)
        return _epoch_seconds(numbers, rule, detail), numbers
    text = pc.utf8_trim_whitespace(pc.cast(column, pa.string()))
    try:  # fast path: every value is ISO-8601 with an offset or Z
        ts = pd.Series(pc.cast(text, pa.timestamp("us", tz="UTC")).to_pandas()).astype("datetime64[us, UTC]")
        return ts, none
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        pass
    try:  # fast path: every value is epoch seconds
        numbers = pc.cast(text, pa.float64()).to_numpy(zero_copy_only=False).astype(np.float64, copy=False)
        return _epoch_seconds(numbers, rule, detail), numbers
    except pa.ArrowInvalid:
        pass
    series = pd.Series(text.to_numpy(zero_copy_only=False), dtype=object)
    numbers = pd.to_numeric(series, errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
    is_number = ~np.isnan(numbers)
    out = _epoch_seconds(np.where(is_number, numbers, np.nan), rule, detail)
    iso = pd.to_datetime(series.where(~is_number), utc=True, format="ISO8601", errors="coerce")
    iso = iso.astype("datetime64[us, UTC]")
    out = out.where(is_number, iso)
    bad = series.notna().to_numpy() & out.isna().to_numpy()
    _mark(rule, detail, bad, "ts_unparseable", "ts is neither ISO-8601 nor epoch seconds")
    return out, np.where(is_number, numbers, np.nan)


def parse_chunk(table: pa.Table, first_row: int) -> ParsedChunk:
    """Type a chunk of a source file whose first row is row ``first_row`` of the file."""
    n = table.num_rows
    rule = np.full(n, None, dtype=object)
    detail = np.full(n, None, dtype=object)
    names = set(table.column_names)
    rid = table["robot_id"]
    rid = pc.cast(rid, pa.string()) if not pa.types.is_string(rid.type) else rid
    ts, ts_number = _timestamps(table["ts"], rule, detail)
    frame = pd.DataFrame(
        {
            "file_row": np.arange(first_row, first_row + n, dtype=np.int64),
            "robot_id": pd.Series(rid.to_pandas(), dtype="str"),
            "ts": ts,
        }
    )
    theta_raw = np.full(n, np.nan)
    for name in NUMERIC:
        values = _numeric(table[name], name, rule, detail) if name in names else np.full(n, np.nan)
        if name == "theta":
            theta_raw = values
        frame[name] = wrap_angle(values) if name == "theta" else values
    nulls = frame["ts"].isna().to_numpy()
    _mark(rule, detail, nulls, "ts_unparseable", "ts is missing")
    return ParsedChunk(frame=frame, rule=rule, detail=detail, theta_raw=theta_raw, ts_number=ts_number)


def raw_text(table: pa.Table, rows: np.ndarray) -> pa.Array:
    """The original values of ``rows`` of ``table`` as ``name=value;...`` text (for the quarantine)."""
    picked = table.take(pa.array(rows, type=pa.int64()))
    parts = []
    for name in picked.column_names:
        col = picked[name]
        text = pc.cast(col, pa.string()) if not pa.types.is_string(col.type) else col
        parts.append(pc.binary_join_element_wise(pa.scalar(f"{name}="), pc.fill_null(text, "<null>"), ""))
    if not parts:
        return pa.nulls(len(rows), pa.string())
    return pc.binary_join_element_wise(*parts, ";")

"""``WindowIndex``: a dataset's ``index.parquet``, one row per window (docs/dataset.md).

Checked with pandera's pandas backend before a dataset is published. Rules fixed by the table are
in :class:`WindowIndex`; the ones that depend on the build (N robots per window, the slide) are
added by :func:`validate_window_index`.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
import pandas as pd
import pandera.pandas as pa
from pandera.typing import Series

SPLIT_NAMES = ["train", "val", "test"]


def _epoch_us(column: pd.Series) -> np.ndarray:
    """Epoch microseconds of a tz-aware timestamp column."""
    return column.dt.tz_convert("UTC").dt.tz_localize(None).to_numpy().astype("datetime64[us]").astype(np.int64)


def _lengths(column: pd.Series) -> np.ndarray:
    return column.map(len).to_numpy()


class WindowIndex(pa.DataFrameModel):
    """One row per window: its id, split, first sample and the robots (farthest first)."""

    window_id: Series[np.int64] = pa.Field(ge=0, unique=True, description="0 .. n-1, train first, then val, test")
    split: Series[str] = pa.Field(isin=SPLIT_NAMES, description="split of every day the window touches")
    start_ts: Series[Annotated[pd.DatetimeTZDtype, "us", "UTC"]] = pa.Field(
        description="first sample (t = 0), a whole UTC second"
    )
    robot_ids: Series[object] = pa.Field(description="robot ids in rank order: list of str, farthest first")
    distance_m: Series[object] = pa.Field(description="distance travelled in the window per slot [m]: list of float")
    segment_ids: Series[object] = pa.Field(description="poses_1hz segment_id per slot: list of int")

    @pa.dataframe_check(error="window_id is 0 .. n-1 in order")
    def ids_dense(cls, df: pd.DataFrame) -> bool:
        return bool((df["window_id"].to_numpy() == np.arange(len(df))).all())

    @pa.dataframe_check(error="start_ts is on whole seconds")
    def whole_seconds(cls, df: pd.DataFrame) -> bool:
        us = _epoch_us(df["start_ts"])
        return bool((us % 1_000_000 == 0).all())

    @pa.dataframe_check(error="robot_ids, distance_m, segment_ids have the same length in every row")
    def same_lengths(cls, df: pd.DataFrame) -> bool:
        n = _lengths(df["robot_ids"])
        return bool((n == _lengths(df["distance_m"])).all() and (n == _lengths(df["segment_ids"])).all())

    @pa.dataframe_check(error="a robot appears at most once per window")
    def robots_unique(cls, df: pd.DataFrame) -> bool:
        return bool(df["robot_ids"].map(lambda r: len(set(r)) == len(r)).all())

    @pa.dataframe_check(error="distance_m is finite, >= 0 and non-increasing within a window")
    def distances_ranked(cls, df: pd.DataFrame) -> bool:
        def ok(d) -> bool:
            d = np.asarray(d, dtype=np.float64)
            return bool(np.isfinite(d).all() and (d >= 0).all() and (np.diff(d) <= 0).all())

        return bool(df["distance_m"].map(ok).all())

    @pa.dataframe_check(error="windows are ordered by split (train, val, test) then start_ts")
    def ordered(cls, df: pd.DataFrame) -> bool:
        rank = df["split"].map({s: i for i, s in enumerate(SPLIT_NAMES)}).fillna(len(SPLIT_NAMES)).to_numpy()
        key = rank.astype(np.int64) * (1 << 40) + _epoch_us(df["start_ts"]) // 1_000_000
        return bool((np.diff(key) > 0).all())

    class Config:
        strict = True
        coerce = False


def validate_window_index(df: pd.DataFrame, top_n: int, slide_s: int) -> pd.DataFrame:
    """Validate ``df`` against :class:`WindowIndex` plus: ``top_n`` robots per window, starts on
    multiples of ``slide_s``. Raises ``pandera.errors.SchemaErrors`` listing every failure."""
    schema = WindowIndex.to_schema()
    extra = [
        pa.Check(
            lambda d: bool((_lengths(d["robot_ids"]) == top_n).all()),
            error=f"every window has exactly top_n = {top_n} robots",
        ),
        pa.Check(
            lambda d: bool(((_epoch_us(d["start_ts"]) // 1_000_000) % slide_s == 0).all()),
            error=f"start_ts is a multiple of slide_s = {slide_s} s in UTC",
        ),
    ]
    full = pa.DataFrameSchema(schema.columns, checks=list(schema.checks) + extra, strict=True, name="WindowIndex")
    return full.validate(df, lazy=True)

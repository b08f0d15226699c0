"""Typing of source chunks: angles, timestamps in every accepted form, text that is not a number."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pyarrow as pa

from pincode.lake.parse import parse_chunk, raw_text


def test_timestamps_iso_epoch_and_parquet_agree():
    expect = pd.Timestamp("2025-01-03T00:00:01.5Z")
    iso = pa.table({"robot_id": ["a"], "ts": ["2025-01-03T00:00:01.500Z"], "x": [0.0], "y": [0.0], "theta": [0.0]})
    epoch_text = iso.set_column(1, "ts", pa.array([str(expect.timestamp())]))
    epoch_num = iso.set_column(1, "ts", pa.array([expect.timestamp()]))
    naive = iso.set_column(1, "ts", pa.array([expect.tz_localize(None).to_pydatetime()], type=pa.timestamp("ms")))
    offset = iso.set_column(1, "ts", pa.array(["2025-01-03T01:00:01.5+01:00"]))
    for table in (iso, epoch_text, epoch_num, naive, offset):
        parsed = parse_chunk(table, 0)
        assert parsed.frame["ts"].iloc[0] == expect, table["ts"]
        assert str(parsed.frame["ts"].dtype) == "datetime64[us, UTC]"
        assert parsed.rule[0] is None


def test_mixed_text_marks_only_bad_rows():
    table = pa.table(
        {
            "robot_id": ["a", "b", "c"],
            "ts": ["2025-01-03T00:00:00Z", "1735862401", "yesterday"],
            "x": ["1.5", "one", "nan"],
            "y": [0.0, 0.0, 0.0],
            "theta": [0.0, 0.0, 0.0],
        }
    )
    parsed = parse_chunk(table, 100)
    assert list(parsed.frame["file_row"]) == [100, 101, 102]
    assert list(parsed.rule) == [None, "not_numeric", "ts_unparseable"]
    assert parsed.frame["x"].iloc[0] == 1.5 and math.isnan(parsed.frame["x"].iloc[2])
    assert parsed.frame["ts"].iloc[1] == pd.Timestamp("2025-01-03T00:00:01Z")
    assert "x is not a number" in parsed.detail[1]
    raw = raw_text(table, np.array([1])).to_pylist()
    assert raw == ["robot_id=b;ts=1735862401;x=one;y=0;theta=0"]


def test_absent_controls_are_null():
    table = pa.table({"robot_id": ["a"], "ts": ["2025-01-03T00:00:00Z"], "x": [1], "y": [2], "theta": [0]})
    frame = parse_chunk(table, 0).frame
    assert frame["v"].isna().all() and frame["omega"].isna().all()
    assert frame["x"].dtype == np.float64

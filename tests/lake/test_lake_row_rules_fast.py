"""The vectorised pre-check (``schemas.raw_log.raw_log_suspects``) changes no quarantine decision.

``row_rules`` given the suspects validates only them (and a sample) with pandera; these tests run
it both ways on chunks holding every row rule, mixed and alone, and require identical rules and
details row by row, and that every row the schema rejects is a suspect.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
import pandera.pandas as pandera
import pyarrow as pa
import pytest

from pincode.lake.land import row_rules
from pincode.lake.parse import parse_chunk
from pincode.schemas.raw_log import raw_log_schema, raw_log_suspects

NOW = dt.datetime(2025, 1, 10, tzinfo=dt.timezone.utc)
LIMITS = dict(
    site_bounds_m=(-100.0, -50.0, 100.0, 50.0),
    max_abs_v_mps=3.0,
    max_abs_omega_radps=6.0,
    ts_min=dt.datetime(2000, 1, 1, tzinfo=dt.timezone.utc),
    ts_future=NOW + dt.timedelta(seconds=300),
    declared=(
        dt.datetime(2025, 1, 3, tzinfo=dt.timezone.utc) - dt.timedelta(seconds=60),
        dt.datetime(2025, 1, 4, tzinfo=dt.timezone.utc) + dt.timedelta(seconds=60),
    ),
)
BAD_TS = [
    "",
    "not a time",
    "1999-12-31T23:59:59Z",
    "2030-01-01T00:00:00Z",
    "2025-01-02T12:00:00Z",
    "2025-01-04T00:00:59Z",
    "2025-01-04T00:01:00Z",
    "2025-01-02T23:59:00Z",
    "1e20",
]
BAD_NUM = ["nan", "inf", "-inf", "abc", "", "1e6", "100.0", "100.0001", "-100.5", "50.0", "51"]
BAD_CTL = ["nan", "inf", "-inf", "3.0", "3.0001", "-7", "6.0", "", "x"]


def _chunk(n: int, seed: int, bad_fraction: float) -> pa.Table:
    """``n`` CSV-like text rows for day 2025-01-03, each field broken with probability ``bad_fraction``."""
    rng = np.random.default_rng(seed)
    sec = rng.integers(0, 86400, n)
    cols = {
        "robot_id": np.array([f"r{k}" for k in rng.integers(0, 5, n)], dtype=object),
        "ts": np.array([f"2025-01-03T{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}.25Z" for s in sec], dtype=object),
        "x": rng.uniform(-99, 99, n).astype(str).astype(object),
        "y": rng.uniform(-49, 49, n).astype(str).astype(object),
        "theta": rng.uniform(-7, 7, n).astype(str).astype(object),
        "v": rng.uniform(-2.9, 2.9, n).astype(str).astype(object),
        "omega": rng.uniform(-5.9, 5.9, n).astype(str).astype(object),
    }
    for name, values in (
        ("robot_id", ["", None]),
        ("ts", BAD_TS + [None]),
        ("x", BAD_NUM),
        ("y", BAD_NUM),
        ("theta", ["nan", "inf", "abc", "", "12.5"]),
        ("v", BAD_CTL),
        ("omega", BAD_CTL),
    ):
        broken = rng.random(n) < bad_fraction
        cols[name][broken] = rng.choice(np.array(values, dtype=object), int(broken.sum()))
    return pa.table({k: pa.array(list(v), pa.string()) for k, v in cols.items()})


def _both_ways(table: pa.Table):
    schema = raw_log_schema(**LIMITS)
    full, fast = parse_chunk(table, 0), parse_chunk(table, 0)
    row_rules(full.frame, schema, full.rule, full.detail)
    suspects = raw_log_suspects(fast.frame, **LIMITS)
    row_rules(fast.frame, schema, fast.rule, fast.detail, suspects)
    return full, fast, suspects


@pytest.mark.parametrize("seed,bad_fraction", [(0, 0.02), (1, 0.2), (2, 0.6)])
def test_suspect_path_marks_the_same_rules_and_details(seed, bad_fraction):
    full, fast, suspects = _both_ways(_chunk(3000, seed, bad_fraction))
    assert full.rule.tolist() == fast.rule.tolist()
    assert full.detail.tolist() == fast.detail.tolist()
    marked = np.array([r is not None for r in full.rule])
    assert marked.sum() > 30  # the chunk really exercises the rules
    assert len({r for r in full.rule if r is not None}) >= 8
    with pytest.raises(pandera.errors.SchemaErrors) as exc:  # the chunk has rows the whole-frame schema rejects
        raw_log_schema(**LIMITS).validate(full.frame, lazy=True)
    rejected = exc.value.failure_cases["index"].dropna().astype(int).unique()
    assert len(rejected) > 10
    assert suspects[rejected].all()  # every row pandera rejects on the whole frame is a suspect (the superset)
    assert marked[rejected].all()  # and has a rule


def test_clean_chunk_has_no_suspects_and_still_checks_dtypes():
    table = _chunk(500, 3, 0.0)
    parsed = parse_chunk(table, 0)
    assert not raw_log_suspects(parsed.frame, **LIMITS).any()
    broken = parsed.frame.assign(x=parsed.frame["x"].astype("float32"))  # a dtype only the sample can catch
    rule = np.full(len(broken), None, dtype=object)
    with pytest.raises(RuntimeError, match="without row failures"):
        row_rules(broken, raw_log_schema(**LIMITS), rule, rule.copy(), raw_log_suspects(broken, **LIMITS))


def test_without_bounds_or_declared_range_the_paths_still_agree():
    limits = {**LIMITS, "site_bounds_m": (), "declared": None}
    table = _chunk(2000, 4, 0.1)
    schema = raw_log_schema(**limits)
    full, fast = parse_chunk(table, 0), parse_chunk(table, 0)
    row_rules(full.frame, schema, full.rule, full.detail)
    row_rules(fast.frame, schema, fast.rule, fast.detail, raw_log_suspects(fast.frame, **limits))
    assert full.rule.tolist() == fast.rule.tolist() and full.detail.tolist() == fast.detail.tolist()

"""The pipeline bench's own logic: log sources, their reuse, and the growth-exponent fits."""

from __future__ import annotations

import json

import pytest

from pincode.bench.pipeline import cached_source, growth_exponents, run_pipeline_bench


def _case(days: int, robots: int, seconds: float) -> dict:
    return {"days": days, "robots": robots, "rows": days * robots * 86400, "total_s": seconds}


def test_growth_exponents_fit_days_and_robots_separately():
    # linear in days, quadratic in robots
    cases = [_case(d, r, d * (r / 10) ** 2) for r in (10, 100) for d in (1, 3, 7)]
    out = growth_exponents(cases)
    assert out["days"] == {"10": pytest.approx(1.0), "100": pytest.approx(1.0)}
    assert out["robots"] == {"1": pytest.approx(2.0), "3": pytest.approx(2.0), "7": pytest.approx(2.0)}
    assert 1.0 < out["all"] < 2.0


def test_growth_exponents_of_cpu_seconds():
    cases = [dict(_case(d, 10, 99.0), cpu_s={"ingest": 2.0 * d, "dataset": 1.0 * d}) for d in (1, 3, 7)]
    out = growth_exponents(cases, lambda c: sum(c["cpu_s"].values()))
    assert out["all"] == pytest.approx(1.0) and out["days"] == {"10": pytest.approx(1.0)}


def test_growth_exponents_leave_out_single_size_groups():
    out = growth_exponents([_case(1, 10, 1.0), _case(3, 10, 3.0)])
    assert out["days"] == {"10": pytest.approx(1.0)}
    assert out["robots"] == {}


def test_synthetic_source_is_written_once_and_reused(tmp_path):
    logs = tmp_path / "logs"
    seconds, reused = cached_source(logs, 1, 2, source="synthetic")
    assert not reused and seconds >= 0
    files = sorted(p.name for p in (logs / "poses").iterdir())
    assert files == ["poses_2026-01-05.parquet"]
    stamp = (logs / "poses" / files[0]).stat().st_mtime_ns
    again, reused = cached_source(logs, 1, 2, source="synthetic")
    assert reused and again == pytest.approx(seconds)
    assert (logs / "poses" / files[0]).stat().st_mtime_ns == stamp
    # a different size is regenerated, not reused
    _, reused = cached_source(logs, 2, 2, source="synthetic")
    assert not reused
    assert len(list((logs / "poses").iterdir())) == 2
    assert json.loads((logs / "simulated.json").read_text())["days"] == 2


def test_unknown_source_is_refused(tmp_path):
    with pytest.raises(ValueError, match="source must be one of"):
        cached_source(tmp_path / "logs", 1, 2, source="nope")


def test_synthetic_pipeline_bench_times_every_stage(tmp_path):
    pipe = run_pipeline_bench([1], [2], tmp_path, quick=True, source="synthetic")
    assert pipe["source"] == "synthetic"
    (case,) = pipe["cases"]
    assert (case["days"], case["robots"], case["source"]) == (1, 2, "synthetic")
    assert case["rows"] >= 2 * 86400  # 86400 records per robot-day plus duplicates
    assert {"ingest_publish", "dataset_resample", "dataset_select"} <= set(case["seconds"])
    assert case["total_s"] == pytest.approx(sum(case["stage_s"].values()))
    assert case["cpu_s"]["ingest"] > 0 and case["cpu_s"]["dataset"] > 0
    assert case["windows"]["train"] > 0
    assert pipe["growth_exponent"] is None
    assert pipe["cpu_growth_exponents"] == {"all": None, "days": {}, "robots": {}}

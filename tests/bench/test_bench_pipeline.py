"""The pipeline bench's own logic: log sources, their reuse, and the growth-exponent fits."""

from __future__ import annotations

import json
import os
import time

import pyarrow.parquet as pq
import pytest

from pincode.bench.pipeline import cached_source, growth_exponents, run_pipeline_bench
from pincode.bench.usage import disk_bytes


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
    started = time.monotonic()
    seconds, reused = cached_source(logs, 1, 2, source="synthetic")
    assert not reused and 0 < seconds <= time.monotonic() - started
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
    """Pass: the one case's rows are the rows of its log files (86400 per robot-day plus 0.4 %
    duplicates); its stage seconds add up to a total below the call's wall time, and each stage's
    CPU seconds lie between 0 and wall time x usable cores; one window of 2 robots per 10 s start
    of the day (60 s windows; a few starts lost near midnight or gaps at most). Each stage's usage:
    its CPU within its wall time x cores, the bytes it wrote through write calls at least the
    bytes on disk of what it makes (the lake's poses, the 1 Hz table), the case folder growing
    stage by stage to its peak; with ``keep="logs"`` only the logs are left, and what is left is
    on disk."""
    started = time.monotonic()
    pipe = run_pipeline_bench([1], [2], tmp_path, quick=True, source="synthetic", keep="logs")
    wall_s = time.monotonic() - started
    assert pipe["source"] == "synthetic"
    (case,) = pipe["cases"]
    assert (case["days"], case["robots"], case["source"]) == (1, 2, "synthetic")
    logs = tmp_path / "pipeline-synthetic-1d-2r" / "logs" / "poses"
    assert case["rows"] == sum(pq.ParquetFile(path).metadata.num_rows for path in logs.rglob("*.parquet"))
    assert 2 * 86400 < case["rows"] < 2 * 86400 * 1.01
    assert {"ingest_publish", "dataset_resample", "dataset_select"} <= set(case["seconds"])
    assert case["total_s"] == pytest.approx(sum(case["stage_s"].values()))
    assert 0 < case["total_s"] < wall_s
    cores = len(os.sched_getaffinity(0))
    assert all(0 < case["cpu_s"][stage] < wall_s * cores for stage in ("ingest", "dataset")), case["cpu_s"]
    starts = 86400 // 10
    assert 0.95 * starts < case["windows"]["train"] <= starts
    assert pipe["growth_exponent"] is None
    assert pipe["cpu_growth_exponents"] == {"all": None, "days": {}, "robots": {}}
    stages = case["stages"]
    assert list(stages) == ["logs", "scan", "ingest", "resample", "dataset"]
    for name, usage in stages.items():
        assert 0 < usage["cpu_s"] <= usage["wall_s"] * cores + 0.05, (name, usage)
        assert usage["off_cpu_s"] >= 0 and usage["disk_bytes"] > 0, (name, usage)
    folders = case["disk_bytes_by_folder"]
    assert stages["ingest"]["wchar"] >= 0.9 * folders["lake/poses"] > 0
    assert stages["resample"]["wchar"] >= 0.9 * folders["lake/poses_1hz"] > 0
    disk = [stages[name]["disk_bytes"] for name in stages]
    assert disk == sorted(disk) and case["disk_peak_bytes"] >= disk[-1]
    assert folders["."] >= folders["logs"] + folders["lake"] + folders["datasets"]
    root = tmp_path / "pipeline-synthetic-1d-2r"
    assert [p.name for p in root.iterdir()] == ["logs"]
    assert case["disk_left_bytes"] == disk_bytes(root) < folders["."]
    assert len(case["content_hash"]) == 64 and case["dataset_id"] == case["parallel"]["dataset_id"]
    assert case["parallel"]["same_content_hash"] and case["parallel"]["same_dataset_id"]


def test_a_case_above_the_serial_limit_runs_the_parallel_pass_alone_and_leaves_nothing(tmp_path, monkeypatch):
    """Pass: with the serial limit below the case (2 robot-days > 1), the default runs the 2-worker
    pass alone (the case's own figures, no ``parallel``, the reason recorded); its stages are
    accounted for; ``keep="none"`` (the default) removes the logs once ingested and leaves the work
    folder empty."""
    import pincode.bench.pipeline as pipeline

    monkeypatch.setattr(pipeline, "SERIAL_MAX_ROBOT_DAYS", 1)
    pipe = run_pipeline_bench([1], [2], tmp_path, quick=True, source="synthetic", workers=2)
    (case,) = pipe["cases"]
    assert case["workers"] == 2 and "parallel" not in case
    assert case["serial_skipped"] == "2 robot-days > 1: the 2-worker pass alone"
    assert set(case["stages"]) == {"logs", "scan", "ingest", "resample", "dataset"}
    assert case["stages"]["ingest"]["cpu_s"] > 0 and case["disk_peak_bytes"] > 0
    assert "logs" not in case["disk_bytes_by_folder"] and "lake/poses_1hz" in case["disk_bytes_by_folder"]
    assert pipe["keep"] == "none" and case["disk_left_bytes"] == 0 and list(tmp_path.iterdir()) == []

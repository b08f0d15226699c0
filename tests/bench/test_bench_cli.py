"""``pincode bench`` runs on tiny cases and writes the JSON of DESIGN §8 (that it works, not how fast)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import torch

from pincode.bench.inference import CHAMPION_PROFILE, InferenceCase, run_inference_bench, synthetic_inputs
from pincode.bench.pipeline import growth_exponent
from pincode.settings import Settings

BF16_ADE_SLACK_M = 0.05
"""How far bf16 may move a quick forecast's ADE [m]. bf16 keeps 8 bits of mantissa: about 3 cm at the
8-16 m the positions reach, so the few-cm ADE of a model trained for 2 s moves by tens of percent
(15 % on an AVX-512 AMD EPYC with native bf16, 4.0 -> 4.6 cm); a relative bound fits only a real
model (the demo's champion: 0.4 %, docs/benchmarks.md)."""


def _run(*args: str) -> subprocess.CompletedProcess:
    """``pincode bench ARGS``; the result carries ``wall_s``, the seconds the command took here."""
    started = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "pincode", "bench", *args], capture_output=True, text=True, timeout=600
    )
    done.wall_s = time.monotonic() - started
    return done


def _log_rows(folder: Path) -> int:
    """Rows in the Parquet pose logs under ``folder`` (from the file footers): what the ingest reads."""
    return sum(pq.ParquetFile(path).metadata.num_rows for path in folder.rglob("*.parquet"))


def test_inference_bench_writes_design_json(tmp_path):
    """Pass: the quick case's sizes; per timed precision, 0 < min <= median <= max < the command's
    wall time, and the throughputs are the case's work over that median; the peak fraction is
    achieved over measured peak, in (0, 1); where bf16 is timed, it changes the ADE (autocast
    applied) by less than :data:`BF16_ADE_SLACK_M`."""
    out = tmp_path / "bench.json"
    done = _run("inference", "--quick", "--json", str(out))
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    assert set(data["machine"]) >= {"cpu", "cores", "torch", "threads"}
    inf = data["inference"]
    assert (inf["batch"], inf["robots"], inf["horizon_s"]) == (16, 10, 10)
    assert inf["flops_per_forward"] > 0
    timed = [p for p in ("fp32", "bf16") if isinstance(inf[p], dict)]  # bf16: a reason where it is not timed
    assert timed[0] == "fp32"
    for precision in timed:
        timing = inf[precision]
        assert 0 < timing["min_s"] <= timing["median_s"] <= timing["max_s"] < done.wall_s
        assert timing["robot_seconds_per_s"] == pytest.approx(16 * 10 * 10 / timing["median_s"])
        assert timing["flops_per_s"] == pytest.approx(inf["flops_per_forward"] / timing["median_s"])
        assert timing["peak_fraction"] == pytest.approx(timing["flops_per_s"] / timing["matmul_peak_flops_per_s"])
        assert math.isfinite(timing["peak_fraction"]) and timing["peak_fraction"] > 0  # a ratio of two timings:
        # above 1 when the load drops between the peak's measurement and the forecast's (the bench prints it)
    if "bf16" in timed:
        bf16 = inf["bf16"]
        assert math.isfinite(bf16["ade_fp32_m"]) and bf16["ade_fp32_m"] > 0
        assert bf16["ade_change"] == pytest.approx(abs(bf16["ade_bf16_m"] - bf16["ade_fp32_m"]) / bf16["ade_fp32_m"])
        assert 0 < abs(bf16["ade_bf16_m"] - bf16["ade_fp32_m"]) < BF16_ADE_SLACK_M
    assert set(inf["latency_batch1"]) == {"10", "100"}
    for robots, latency in inf["latency_batch1"].items():
        assert latency["groups"] == int(robots) // 10  # spatial groups of 10 robots
        assert 0 < latency["joint_grouped_s"] < done.wall_s and 0 < latency["per_robot_s"] < done.wall_s
    assert "robot-s/s" in done.stdout


def test_bf16_forecast_stays_within_tolerance_of_fp32():
    """Pass: on a CPU with native bf16, bf16 autocast changes the ADE (so it was applied) by less than
    :data:`BF16_ADE_SLACK_M`. Skipped elsewhere: there the bench runs no bf16 at all, which
    tests/bench/test_bench_inference.py::test_unsupported_cpu_never_runs_bf16 checks on any CPU."""
    from pincode.bench.machine import bf16_support

    support = bf16_support()
    if not support.native:
        pytest.skip(f"needs native bf16, this CPU: {support.reason}")
    torch.set_num_threads(1)
    case = InferenceCase(batch=8, horizon_s=10, repeats=1, peak_n=128, train_s=2.0)
    result = run_inference_bench(case, quick=True, champion=Settings.load(CHAMPION_PROFILE).stage.model)
    bf16 = result["bf16"]
    assert isinstance(bf16, dict), bf16  # timed and measured, not a reason string
    assert 0 < abs(bf16["ade_bf16_m"] - bf16["ade_fp32_m"]) < BF16_ADE_SLACK_M


@pytest.mark.parametrize("layout", ["per_robot", "joint"])
def test_training_bench_reports_fp32_bf16_and_ddp(tmp_path, layout):
    """Pass: the quick run's size (batch 4, 1 step, 10 s horizon); the headline rates are the
    10 s row of the table; each rate lies between one batch per command wall time and one batch
    per 10 us."""
    out = tmp_path / "train.json"
    done = _run("training", "--quick", "--layout", layout, "--json", str(out))
    assert done.returncode == 0, done.stderr
    training = json.loads(out.read_text())["training"]
    assert training["layout"] == layout
    assert (training["batch"], training["steps"], training["windows_per_s_horizon_s"]) == (4, 1, 10)
    rates = training["windows_per_s"]
    assert set(rates) == {"fp32", "bf16", "ddp2"}
    assert {k: rates[k] for k in ("fp32", "bf16")} == training["by_horizon_s"]["10"]
    if not training["bf16_support"]["native"]:  # never timed: the reason instead
        assert rates.pop("bf16").startswith("unsupported on this CPU")
    rates["torchcde"] = training["torchcde_windows_per_s"]
    before_after = training["before_after"]["by_horizon_s"]["10"]
    assert before_after["after"] == rates["fp32"]
    assert before_after["speedup"] == pytest.approx(rates["fp32"] / before_after["before"])
    rates["before"] = before_after["before"]
    assert all(4 / done.wall_s < rate < 4 / 1e-5 for rate in rates.values()), rates
    assert f"layout {layout}" in done.stdout


def test_synthetic_truth_is_a_unicycle_integration():
    pose0, controls, truth = synthetic_inputs(2, 3, 10)
    assert truth.shape == (2, 3, 11, 3)
    assert torch.equal(truth[:, :, 0], pose0)
    # a robot with v = 0 throughout stays put
    step = (truth[:, :, 1:, :2] - truth[:, :, :-1, :2]).norm(dim=-1)
    assert torch.allclose(step, controls[..., :-1, 0], atol=0.05)


def test_growth_exponent_of_linear_and_quadratic_costs():
    rows = [1_000, 10_000, 100_000]
    assert growth_exponent(rows, [r * 2e-6 for r in rows]) == pytest.approx(1.0)
    assert growth_exponent(rows, [(r / 1e3) ** 2 for r in rows]) == pytest.approx(2.0)
    assert growth_exponent([5, 5], [1.0, 2.0]) is None


def test_bad_option_is_one_line_error():
    done = _run("inference", "--quick", "--batch", "0")
    assert done.returncode == 2
    assert done.stderr.strip() == "error: --batch: must be >= 1, got 0"


def test_pipeline_bench_runs_simulate_ingest_and_build(tmp_path):
    """Pass: two quick cases (1 and 2 days of 2 robots); each case's rows are the rows of its
    simulated pose files; peak memory is a real process's (50 MB .. 16 GB) and the larger step's;
    the stages add up to the case total, below the command's wall time, and each stage's phases
    (run one after another) are positive and add up to at most the stage; the growth exponent is
    the fit of the cases' own rows and seconds."""
    out = tmp_path / "pipe.json"
    done = _run("pipeline", "--quick", "--json", str(out), "--workdir", str(tmp_path / "work"), "--keep", "logs")
    assert done.returncode == 0, done.stderr
    pipe = json.loads(out.read_text())["pipeline"]
    assert [(c["days"], c["robots"]) for c in pipe["cases"]] == [(1, 2), (2, 2)]
    assert pipe["keep"] == "logs" and sorted(p.name for p in (tmp_path / "work").iterdir()) == [
        "pipeline-1d-2r",
        "pipeline-2d-2r",
    ]
    assert all(sorted(p.name for p in folder.iterdir()) == ["logs"] for folder in (tmp_path / "work").iterdir())
    for case in pipe["cases"]:
        case_dir = tmp_path / "work" / f"pipeline-{case['days']}d-{case['robots']}r"
        assert case["rows"] == _log_rows(case_dir / "logs" / "poses")
        assert 50 < case["peak_rss_mb"] < 16_384
        assert case["peak_rss_mb"] == max(case["peak_rss_mb_by_step"].values())
        assert {"ingest_read", "dataset_resample"} <= set(case["seconds"])
        assert case["total_s"] == pytest.approx(sum(case["stage_s"].values()))
        assert 0 < case["total_s"] < done.wall_s
        for stage, total in case["stage_s"].items():
            parts = [v for k, v in case["seconds"].items() if k.startswith(f"{stage}_")]
            assert parts and all(v > 0 for v in parts), (stage, case["seconds"])
            assert sum(parts) <= total + 0.01, (stage, total, case["seconds"])  # phase seconds are rounded to ms
    assert pipe["cases"][1]["rows"] > pipe["cases"][0]["rows"]
    rows, seconds = [c["rows"] for c in pipe["cases"]], [c["total_s"] for c in pipe["cases"]]
    assert pipe["growth_exponent"] == pytest.approx(growth_exponent(rows, seconds))


def test_pipeline_bench_takes_the_synthetic_source(tmp_path):
    """Pass: ``--source synthetic`` is used and recorded; the rows are those of its files."""
    out = tmp_path / "pipe.json"
    done = _run(
        "pipeline",
        "--quick",
        "--source",
        "synthetic",
        "--days",
        "1",
        "--json",
        str(out),
        "--workdir",
        str(tmp_path / "work"),
        "--keep",
        "logs",
    )
    assert done.returncode == 0, done.stderr
    pipe = json.loads(out.read_text())["pipeline"]
    assert pipe["source"] == "synthetic" and pipe["cases"][0]["source"] == "synthetic"
    rows = pipe["cases"][0]["rows"]
    assert rows == _log_rows(tmp_path / "work" / "pipeline-synthetic-1d-2r" / "logs" / "poses")
    assert 2 * 86400 < rows < 2 * 86400 * 1.01  # 86400 records per robot-day plus 0.4 % duplicates

"""``pincode bench`` runs on tiny cases and writes the JSON of DESIGN §8 (that it works, not how fast)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import torch

from pincode.bench.inference import InferenceCase, run_inference_bench, synthetic_inputs
from pincode.bench.pipeline import growth_exponent


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pincode", "bench", *args], capture_output=True, text=True, timeout=600)


def test_inference_bench_writes_design_json(tmp_path):
    out = tmp_path / "bench.json"
    done = _run("inference", "--quick", "--json", str(out))
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    assert set(data["machine"]) >= {"cpu", "cores", "torch", "threads"}
    inf = data["inference"]
    assert (inf["batch"], inf["robots"], inf["horizon_s"]) == (16, 10, 10)
    for precision in ("fp32", "bf16"):
        assert inf[precision]["median_s"] > 0
        assert 0 < inf[precision]["peak_fraction"]
    assert inf["bf16"]["ade_change"] >= 0
    assert set(inf["latency_batch1"]) == {"10", "100"}
    assert "robot-s/s" in done.stdout


def test_bf16_forecast_stays_within_tolerance_of_fp32():
    torch.set_num_threads(1)
    result = run_inference_bench(InferenceCase(batch=8, horizon_s=10, repeats=1, peak_n=128), quick=True)
    assert result["bf16"]["ade_change"] < 0.01


@pytest.mark.parametrize("layout", ["per_robot", "joint"])
def test_training_bench_reports_fp32_bf16_and_ddp(tmp_path, layout):
    out = tmp_path / "train.json"
    done = _run("training", "--quick", "--layout", layout, "--json", str(out))
    assert done.returncode == 0, done.stderr
    training = json.loads(out.read_text())["training"]
    assert training["layout"] == layout
    rates = training["windows_per_s"]
    assert set(rates) == {"fp32", "bf16", "ddp2"}
    assert all(rate > 0 for rate in rates.values())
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
    out = tmp_path / "pipe.json"
    done = _run("pipeline", "--quick", "--json", str(out), "--workdir", str(tmp_path / "work"))
    assert done.returncode == 0, done.stderr
    pipe = json.loads(out.read_text())["pipeline"]
    assert [(c["days"], c["robots"]) for c in pipe["cases"]] == [(1, 2), (2, 2)]
    for case in pipe["cases"]:
        assert case["rows"] > 0 and case["peak_rss_mb"] > 0
        assert {"ingest_read", "dataset_resample"} <= set(case["seconds"])
    assert pipe["cases"][1]["rows"] > pipe["cases"][0]["rows"]
    assert isinstance(pipe["growth_exponent"], float)


def test_pipeline_bench_takes_the_synthetic_source(tmp_path):
    out = tmp_path / "pipe.json"
    done = _run("pipeline", "--quick", "--source", "synthetic", "--days", "1", "--json", str(out),
                "--workdir", str(tmp_path / "work"))
    assert done.returncode == 0, done.stderr
    pipe = json.loads(out.read_text())["pipeline"]
    assert pipe["source"] == "synthetic" and pipe["cases"][0]["source"] == "synthetic"
    assert pipe["cases"][0]["rows"] > 0

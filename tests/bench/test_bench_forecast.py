"""``pincode bench forecast``: the latency curve's JSON on tiny floors (that it works, not how fast)."""

import json
import subprocess
import sys


def test_forecast_bench_writes_a_curve_per_model(tmp_path):
    """Pass: a curve per paper-size model with every batch asked for; throughput is the batch's
    robot-seconds over its median seconds; the peak is the batch of the highest throughput."""
    out = tmp_path / "forecast.json"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pincode",
            "bench",
            "forecast",
            "--paper",
            "--robots",
            "10",
            "--horizon",
            "3",
            "--batches",
            "1,2",
            "--repeats",
            "1",
            "--threads",
            "1",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    doc = json.loads(out.read_text())
    assert (doc["robots"], doc["horizon_s"], doc["threads"]) == (10, 3, 1)
    assert set(doc) == {"robots", "horizon_s", "threads", "load_average", "models", "load_average_after"}
    assert set(doc["models"]) == {"paper_joint", "paper_per_robot"}
    for name, res in doc["models"].items():
        assert set(res["by_batch"]) == {"1", "2"}
        for b, r in res["by_batch"].items():
            assert r["seconds"] > 0 and r["robot_s_per_s"] == int(b) * 10 * 3 / r["seconds"]
        assert res["latency_s"] == res["by_batch"]["1"]["seconds"]
        assert str(res["peak_batch"]) == max(res["by_batch"], key=lambda b: res["by_batch"][b]["robot_s_per_s"])
        assert name in done.stdout

"""The suite's own guards (tests/conftest.py): torch's global state restored after each test, the
port-collision check of the server fixtures, and the markers ``make test-fast`` leaves out."""

import subprocess
import sys
from pathlib import Path

import torch

from tests.conftest import _restore_torch_state, _torch_state, port_was_taken

ROOT = Path(__file__).resolve().parents[1]


def test_every_global_torch_setting_a_test_changes_is_put_back():
    before = _torch_state(torch)
    try:
        torch.set_num_threads(before["num_threads"] + 1)
        torch.set_default_dtype(torch.float64)
        torch.set_grad_enabled(False)
        torch.use_deterministic_algorithms(True, warn_only=True)
        torch.autograd.set_detect_anomaly(True)
        torch.set_float32_matmul_precision("medium")
        changed = _torch_state(torch)
        assert {k for k in before if changed[k] != before[k]} == set(before)
    finally:
        _restore_torch_state(torch, before)
    assert _torch_state(torch) == before


def test_a_port_taken_before_the_server_bound_it_is_recognised():
    assert port_was_taken("ERROR:    [Errno 98] error while attempting to bind on address ('127.0.0.1', 5000)")
    assert port_was_taken("OSError: [Errno 98] Address already in use")
    assert port_was_taken("[services] port 127.0.0.1:4200 is taken by another process; set PREFECT_PORT")
    assert not port_was_taken("[services] mlflow died; last log lines:\nModuleNotFoundError: No module named 'x'")


def _collected(*args: str) -> list[str]:
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    return [line for line in done.stdout.splitlines() if "::" in line]


def test_tests_that_start_servers_or_run_benches_are_marked_for_test_fast():
    """Pass: the marker comes from the fixture (``mlflow_server``) or the folder (tests/bench), so
    ``-m "not services and not bench"`` keeps the in-process pyfunc test and drops the served one
    and every bench test."""
    files = ("tests/registry/test_serving.py", "tests/bench/test_bench_cli.py")
    fast = _collected(*files, "-m", "not services and not bench")
    assert fast == ["tests/registry/test_serving.py::test_forecast_frame_matches_the_model"]
    left_out = _collected(*files, "-m", "services or bench")
    assert "tests/registry/test_serving.py::test_champion_is_served_by_mlflow_models_serve" in left_out
    assert {n.split("::")[0] for n in left_out} == set(files) and len(left_out) >= 4

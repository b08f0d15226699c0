"""Shared test settings: small thread counts so the suite behaves on a 2-core machine (one torch thread
for the tiny models of tests/baselines, eval, model, train); the one
real MLflow server of a session (tests/registry serving, tests/reliability registry concurrency)."""

import os
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("OMP_NUM_THREADS", "2")


ONE_TORCH_THREAD = {"baselines", "eval", "model", "train"}
"""Test folders of tiny models: one torch thread each (on the shared 2-core machine two threads contend
with the other processes; measured 7-10x slower under load)."""


@pytest.fixture(autouse=True)
def _one_torch_thread(request):
    """In the folders of :data:`ONE_TORCH_THREAD`, run the test on one torch thread and restore the count after."""
    if Path(request.node.path).parent.name not in ONE_TORCH_THREAD:
        yield
        return
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def pytest_addoption(parser):
    """``--count N``: kill points for tests/reliability (default 20; also env PINCODE_KILL_COUNT)."""
    parser.addoption("--count", type=int, default=None, help="kill points drawn by tests/reliability (default 20)")


@pytest.fixture(scope="session")
def mlflow_server(tmp_path_factory):
    """A real ``mlflow server`` on a free loopback port (SQLite store, local artifacts); its URI."""
    import signal
    import subprocess
    import sys
    import time
    import urllib.request

    from tests.flows.conftest import free_port

    root = tmp_path_factory.mktemp("mlflow-server")
    port = free_port()
    proc = subprocess.Popen(
        [
            str(Path(sys.executable).parent / "mlflow"),
            "server",
            "--backend-store-uri",
            f"sqlite:///{root}/mlflow.db",
            "--artifacts-destination",
            str(root / "artifacts"),
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--workers",
            "1",
            "--uvicorn-opts",
            "--timeout-keep-alive 120",
        ],  # as infra/services.sh
        stdout=open(root / "server.log", "wb"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    uri = f"http://127.0.0.1:{port}"
    try:
        for _ in range(240):
            try:
                with urllib.request.urlopen(f"{uri}/health", timeout=2):
                    break
            except OSError:
                assert proc.poll() is None, (root / "server.log").read_text()[-2000:]
                time.sleep(0.5)
        yield uri
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=3)
        except subprocess.TimeoutExpired:  # its graceful shutdown can take 10+ s; the store is a temp dir
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)

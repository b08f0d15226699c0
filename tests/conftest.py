"""Shared test settings: small thread counts so the suite behaves on a 2-core machine (one torch thread
for the tiny models of tests/baselines, eval, model, train) and torch's global state restored after
every test; the markers of ``make test-fast`` and the xdist group of the service tests; the real
services of a session (``services``: Prefect server, worker and MLflow server; ``mlflow_server``: the
same MLflow server, or one of its own where the session starts no ``services``)."""

import os
import socket
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("OMP_NUM_THREADS", "2")
# MLflow 3's telemetry client sets and unsets _MLFLOW_TELEMETRY_SESSION_ID in os.environ while another
# thread may be iterating it (urllib's proxy lookup in the MLflow client): a KeyError failed a flow test
# (tests/flows/test_alerts.py, 2026-12-25). Off for the suite and the services it starts (infra/services.sh).
os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")


ONE_TORCH_THREAD = {"baselines", "eval", "model", "train"}
"""Test folders of tiny models: one torch thread each (on the shared 2-core machine two threads contend
with the other processes; measured 7-10x slower under load)."""

SERVICE_FIXTURES = {"services", "on_services", "mlflow_server"}
"""Fixtures that start real servers (Prefect server and worker, MLflow server): their tests are marked
``services`` and left out of ``make test-fast``."""

BENCH_FOLDERS = {"bench"}
"""Test folders that run the benchmarks (``pincode bench ...``): their tests are marked ``bench``."""


SERVICES_GROUP = "services"
"""The pytest-xdist group of every test marked ``services``: under ``-n 2 --dist loadgroup`` (``make
test``) they all run in one worker, so the session's servers start once, in that worker."""


def pytest_collection_modifyitems(config, items):
    """Mark every test that uses a service fixture (directly or through another fixture) ``services``
    (and put it in the xdist group :data:`SERVICES_GROUP`), and every test under tests/bench ``bench``,
    so ``-m "not services and not bench"`` selects the rest."""
    for item in items:
        if SERVICE_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.services)
            item.add_marker(pytest.mark.xdist_group(SERVICES_GROUP))
        if Path(item.path).parent.name in BENCH_FOLDERS:
            item.add_marker(pytest.mark.bench)


def _torch_state(torch) -> dict:
    """The process-wide torch settings a test can change and the next test would inherit."""
    return {
        "num_threads": torch.get_num_threads(),
        "default_dtype": torch.get_default_dtype(),
        "grad_enabled": torch.is_grad_enabled(),
        "deterministic": (
            torch.are_deterministic_algorithms_enabled(),
            torch.is_deterministic_algorithms_warn_only_enabled(),
        ),
        "anomaly": torch.is_anomaly_enabled(),
        "matmul_precision": torch.get_float32_matmul_precision(),
    }


def _restore_torch_state(torch, state: dict) -> None:
    torch.set_num_threads(state["num_threads"])
    torch.set_default_dtype(state["default_dtype"])
    torch.set_grad_enabled(state["grad_enabled"])
    enabled, warn_only = state["deterministic"]
    torch.use_deterministic_algorithms(enabled, warn_only=warn_only)
    torch.autograd.set_detect_anomaly(state["anomaly"])
    torch.set_float32_matmul_precision(state["matmul_precision"])


@pytest.fixture(autouse=True)
def _torch_global_state(request):
    """Restore torch's global settings after every test (thread count, default dtype, grad mode,
    deterministic algorithms, anomaly detection, float32 matmul precision); in the folders of
    :data:`ONE_TORCH_THREAD` run the test on one torch thread.

    ``torch.set_num_interop_threads`` cannot be undone (torch refuses a second call once parallel
    work has run), so a test that changes the inter-op thread count fails here: run such code in a
    subprocess."""
    import torch

    before = _torch_state(torch)
    interop = torch.get_num_interop_threads()
    if Path(request.node.path).parent.name in ONE_TORCH_THREAD:
        torch.set_num_threads(1)
    yield
    after = _torch_state(torch)
    if after != before:
        _restore_torch_state(torch, before)
    assert torch.get_num_interop_threads() == interop, (
        f"the test changed torch's inter-op threads {interop} -> {torch.get_num_interop_threads()}, which "
        "cannot be restored for the tests after it: run that code in a subprocess"
    )


def pytest_addoption(parser):
    """``--count N``: kill points for tests/reliability (default 20; also env PINCODE_KILL_COUNT)."""
    parser.addoption("--count", type=int, default=None, help="kill points drawn by tests/reliability (default 20)")


PORT_TAKEN = ("address already in use", "errno 98", "taken by another process")
"""What a server's log says when the free port picked for it was taken before it could bind it."""


def port_was_taken(log: str) -> bool:
    """True when ``log`` reports that a server could not bind its port (another process got it first)."""
    return any(sign in log.lower() for sign in PORT_TAKEN)


def _start_mlflow_server(root: Path, port: int):
    import subprocess
    import sys

    return subprocess.Popen(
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
        env={**os.environ, "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"},  # as infra/services.sh
        stdout=open(root / "server.log", "ab"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def _stop(proc) -> None:
    import signal
    import subprocess

    if proc.poll() is not None:
        return
    os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=3)
    except subprocess.TimeoutExpired:  # its graceful shutdown can take 10+ s; the store is a temp dir
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)


# The real local services (`infra/services.sh start` on free loopback ports): one Prefect server, one
# process worker and one MLflow server (SQLite, local artifacts) per test session, in a temporary
# state folder; each test of ``on_services`` gets its own Prefect result storage, so no cached result
# leaks in from ~/.prefect or from another test. ``mlflow_server`` is that MLflow server whenever the
# session runs a test of ``services`` too (one MLflow server per pytest run).

ROOT = Path(__file__).resolve().parents[1]


def free_ports(n: int) -> list[int]:
    """``n`` distinct loopback ports that were free a moment ago (all bound at once, then released).

    The server that gets one binds it later, so another process can take it in between: the
    fixtures that start servers retry on another port when the server's log says so
    (:func:`tests.conftest.port_was_taken`)."""
    sockets = [socket.socket() for _ in range(n)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def free_port() -> int:
    """One loopback port that was free a moment ago (see :func:`free_ports`)."""
    return free_ports(1)[0]


@dataclass
class Services:
    env: dict
    api_url: str
    mlflow_uri: str
    state: Path

    def sh(self, *args, timeout=600):
        return subprocess.run(
            ["bash", str(ROOT / "infra" / "services.sh"), *args],
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )


@pytest.fixture(scope="session")
def services(tmp_path_factory):
    """The session's Prefect server, process worker and MLflow server (``infra/services.sh start``).

    Started on free ports; when one was taken before its server bound it (the script's port check,
    or a server that died with "address already in use", or one that stopped being healthy), the
    services are stopped and started again on other ports (3 tries). Any other failure fails here
    with the script's output (it ends with the failing service's log lines)."""
    for attempt in range(3):
        state = tmp_path_factory.mktemp("state")  # fresh logs and pid files per try
        prefect_port, mlflow_port = free_ports(2)
        env = {**os.environ, "PINCODE_STATE_DIR": str(state), "PREFECT_PORT": str(prefect_port)}
        env["MLFLOW_PORT"] = str(mlflow_port)
        env.pop("PREFECT_API_URL", None)
        env.pop("MLFLOW_TRACKING_URI", None)
        svc = Services(env, f"http://127.0.0.1:{prefect_port}/api", f"http://127.0.0.1:{mlflow_port}", state)
        started = svc.sh("start")
        said = started.stdout + started.stderr
        if started.returncode == 0:
            status = svc.sh("status")  # each server still up and answering: none lost its port to another
            if status.returncode == 0:
                break
            said += status.stdout + status.stderr
            for name in ("prefect", "mlflow"):
                said += (state / f"{name}.log").read_text(errors="replace")[-2000:]
        svc.sh("stop", timeout=120)
        if not (port_was_taken(said) and attempt < 2):
            pytest.fail(f"infra/services.sh start failed (try {attempt + 1}):\n{said[-6000:]}")
    try:
        yield svc
    finally:
        svc.sh("stop", timeout=120)


@pytest.fixture(scope="session")
def deployed(services):
    """``prefect deploy --all`` from prefect.yaml onto the session's Prefect server, once per session
    (its tests read the deployments or trigger them: one deployment per pytest run); the services."""
    env = {**services.env, "PREFECT_API_URL": services.api_url, "PREFECT_HOME": str(services.state / "prefect")}
    out = subprocess.run(
        [str(ROOT / ".venv" / "bin" / "prefect"), "--no-prompt", "deploy", "--all"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    return services


@pytest.fixture
def on_services(services, tmp_path, monkeypatch):
    """Point this process at the session's servers, with fresh result storage under tmp_path."""
    from prefect.settings import PREFECT_API_URL, PREFECT_RESULTS_LOCAL_STORAGE_PATH, temporary_settings

    monkeypatch.setenv("MLFLOW_TRACKING_URI", services.mlflow_uri)
    with temporary_settings(
        updates={PREFECT_API_URL: services.api_url, PREFECT_RESULTS_LOCAL_STORAGE_PATH: str(tmp_path / "results")}
    ):
        yield services


MLFLOW_START_S = 180.0
"""Seconds the MLflow server gets to answer ``/health`` (it imports for 10-60 s on the loaded machine)."""


def _session_starts_services(session) -> bool:
    """True when a collected test of ``session`` uses the ``services`` fixture (directly or not)."""
    return any("services" in getattr(item, "fixturenames", ()) for item in session.items)


@pytest.fixture(scope="session")
def mlflow_server(request, tmp_path_factory):
    """A real ``mlflow server`` on a free loopback port (SQLite store, local artifacts); its URI.

    When the session also runs tests of ``services`` (``make test``), it is that fixture's MLflow
    server: one tracking server per pytest run (tests register under their own model names). Else
    one of its own: the port is picked free and then bound by the server, so another process can take
    it in between: then the server is started again on another port (3 tries). A server that dies or
    never answers its health check fails the session's tests that need it, with the tail of its log."""
    import time
    import urllib.request

    if _session_starts_services(request.session):
        yield request.getfixturevalue("services").mlflow_uri
        return
    root = tmp_path_factory.mktemp("mlflow-server")
    log = root / "server.log"
    for attempt in range(3):
        port = free_port()
        log.write_bytes(b"")
        proc = _start_mlflow_server(root, port)
        uri = f"http://127.0.0.1:{port}"
        up, deadline = False, time.monotonic() + MLFLOW_START_S
        while proc.poll() is None and time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"{uri}/health", timeout=2):
                    up = True
                    break
            except OSError:
                time.sleep(0.5)
        if up:
            time.sleep(0.5)  # a server that lost the port to another one answering /health dies now
            up = proc.poll() is None
        if up:
            break
        died = proc.poll() is not None
        how = f"exited with {proc.returncode}" if died else f"gave no /health in {MLFLOW_START_S:.0f} s"
        _stop(proc)
        tail = log.read_text(errors="replace")[-3000:]
        if not (port_was_taken(tail) and attempt < 2):
            pytest.fail(f"mlflow server on port {port} {how} (try {attempt + 1}); its log ends:\n{tail}")
    try:
        yield uri
    finally:
        _stop(proc)

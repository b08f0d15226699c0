"""Real local services for the flow tests: `infra/services.sh start` on free loopback ports.

One Prefect server, one process worker and one MLflow server (SQLite, local artifacts) per test
session, in a temporary state folder; each test gets its own Prefect result storage, so no
cached result leaks in from ~/.prefect or from another test.
"""

import os
import socket
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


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
    from tests.conftest import port_was_taken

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


@pytest.fixture
def on_services(services, tmp_path, monkeypatch):
    """Point this process at the session's servers, with fresh result storage under tmp_path."""
    from prefect.settings import PREFECT_API_URL, PREFECT_RESULTS_LOCAL_STORAGE_PATH, temporary_settings

    monkeypatch.setenv("MLFLOW_TRACKING_URI", services.mlflow_uri)
    with temporary_settings(
        updates={PREFECT_API_URL: services.api_url, PREFECT_RESULTS_LOCAL_STORAGE_PATH: str(tmp_path / "results")}
    ):
        yield services

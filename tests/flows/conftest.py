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


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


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
    state = tmp_path_factory.mktemp("state")
    env = {
        **os.environ,
        "PINCODE_STATE_DIR": str(state),
        "PREFECT_PORT": str(free_port()),
        "MLFLOW_PORT": str(free_port()),
    }
    env.pop("PREFECT_API_URL", None)
    env.pop("MLFLOW_TRACKING_URI", None)
    svc = Services(env, f"http://127.0.0.1:{env['PREFECT_PORT']}/api", f"http://127.0.0.1:{env['MLFLOW_PORT']}", state)
    started = svc.sh("start")
    assert started.returncode == 0, started.stdout + started.stderr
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

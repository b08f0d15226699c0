"""Two overlapping `prefect deployment run 'monthly-retrain/monthly'` triggers never train at once.

The real path: `prefect deploy --all` from prefect.yaml onto the session's server (once per session:
the ``deployed`` fixture), two triggers through the CLI a moment apart, the process worker of
`infra/services.sh` running them. Pass
criterion: both runs complete, their running intervals do not overlap, and the second one waited
in ``AwaitingConcurrencySlot`` (the deployment's ``concurrency_limit: 1`` with ``ENQUEUE``).
"""

from __future__ import annotations

import asyncio
import re
import subprocess
import time

import pytest

from tests.flows.conftest import ROOT
from tests.flows.tiny import MONTH, write_profile, write_source

pytestmark = pytest.mark.slow

PREFECT = str(ROOT / ".venv" / "bin" / "prefect")


def _prefect(services, *args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    env = {**services.env, "PREFECT_API_URL": services.api_url, "PREFECT_HOME": str(services.state / "prefect")}
    return subprocess.run(
        [PREFECT, "--no-prompt", *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout
    )


async def _runs(api_url: str, ids: list[str], timeout_s: float = 900.0):
    from prefect.client.orchestration import get_client
    from prefect.settings import PREFECT_API_URL, temporary_settings

    with temporary_settings(updates={PREFECT_API_URL: api_url}):
        async with get_client() as client:
            deadline = time.monotonic() + timeout_s
            while True:
                runs = [await client.read_flow_run(i) for i in ids]
                if all(r.state is not None and r.state.is_final() for r in runs):
                    break
                if time.monotonic() > deadline:
                    pytest.fail(f"flow runs not finished after {timeout_s} s: {[r.state_name for r in runs]}")
                await asyncio.sleep(2.0)
            histories = [[s.name for s in await client.read_flow_run_states(i)] for i in ids]
            return runs, histories


def test_overlapping_triggers_queue_and_never_run_together(deployed, tmp_path):
    services = deployed  # `prefect deploy --all` ran once for the session
    source = write_source(tmp_path / "source", robots=3, minutes=8)
    profile = write_profile(tmp_path / "tiny.toml", steps=2, ae_steps=2, model_name="pincode-forecaster-queue")

    ids = []
    for _ in range(2):
        out = _prefect(
            services,
            "deployment",
            "run",
            "monthly-retrain/monthly",
            "-p",
            f"month={MONTH}",
            "-p",
            f"source={source}",
            "-p",
            f"profile={profile}",
            "-p",
            f"data_root={tmp_path / 'data'}",
        )
        assert out.returncode == 0, out.stdout + out.stderr
        found = re.search(r"UUID:\s*([0-9a-f-]{36})", out.stdout)
        assert found, out.stdout
        ids.append(found.group(1))

    runs, histories = asyncio.run(_runs(services.api_url, ids))
    assert [r.state_name for r in runs] == ["Completed", "Completed"], histories
    first, second = sorted(runs, key=lambda r: r.start_time)
    assert first.end_time <= second.start_time, "two retrains ran at the same time"
    waited = [h for h in histories if "AwaitingConcurrencySlot" in h]
    assert waited, f"no run waited for the concurrency slot: {histories}"

"""`make demo` deploys only `monthly-retrain/monthly-demo` (infra/deploy_demo.sh), never production's cron.

Slow: the demo's deploy step on a fresh Prefect server (``prefect_test_harness``): afterwards the only
deployment is monthly-demo and no deployment has a schedule; on a server where an earlier
``prefect deploy`` left ``monthly`` (cron 03:00 on the 1st), the step pauses that schedule.
"""

from __future__ import annotations

import asyncio
import os
import subprocess

import pytest

from tests.flows.conftest import ROOT

PREFECT = str(ROOT / ".venv" / "bin" / "prefect")


def test_demo_sh_deploys_through_the_demo_step_only():
    demo = (ROOT / "infra" / "demo.sh").read_text()
    step = (ROOT / "infra" / "deploy_demo.sh").read_text()
    assert "bash infra/deploy_demo.sh" in demo and "deploy --all" not in demo
    commands = [line for line in step.splitlines() if line.startswith('"$VENV/bin/prefect"')]
    assert commands == ['"$VENV/bin/prefect" --no-prompt deploy --name monthly-demo']


async def _deployments():
    from prefect.client.orchestration import get_client

    async with get_client() as client:
        return {d.name: d for d in await client.read_deployments()}


@pytest.mark.slow
def test_the_demo_deploy_leaves_monthly_demo_alone_and_no_active_schedule(tmp_path):
    from prefect.settings import PREFECT_API_URL
    from prefect.testing.utilities import prefect_test_harness

    with prefect_test_harness(server_startup_timeout=180):
        env = {**os.environ, "PREFECT_API_URL": PREFECT_API_URL.value(), "PREFECT_HOME": str(tmp_path / "home")}

        def run(*cmd):
            out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
            assert out.returncode == 0, out.stdout + out.stderr
            return out.stdout

        run(PREFECT, "--no-prompt", "work-pool", "create", "pincode-process", "--type", "process")
        run("bash", "infra/deploy_demo.sh")
        deployments = asyncio.run(_deployments())
        assert list(deployments) == ["monthly-demo"]
        demo = deployments["monthly-demo"]
        assert not demo.schedules and demo.parameters["profile"] == "demo"
        assert demo.entrypoint == "flows/monthly_retrain.py:monthly_retrain"

        # an earlier `prefect deploy --all` (or --name monthly) left production's cron on this server
        run(PREFECT, "--no-prompt", "deploy", "--name", "monthly")
        assert [s.active for s in asyncio.run(_deployments())["monthly"].schedules] == [True]
        out = run("bash", "infra/deploy_demo.sh")
        assert "paused schedule" in out
        deployments = asyncio.run(_deployments())
        assert set(deployments) == {"monthly", "monthly-demo"}
        assert not any(s.active for d in deployments.values() for s in d.schedules)
        assert not deployments["monthly-demo"].schedules

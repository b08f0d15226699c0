"""prefect.yaml: deployment `monthly` of flow `monthly-retrain` (profile production), monthly cron, one
run at a time; deployment `monthly-demo` (profile demo, unscheduled) for `make demo`."""

import datetime as dt
import inspect
from pathlib import Path

import pytest
import yaml

from pincode.core.months import previous_month

ROOT = Path(__file__).resolve().parents[2]


def load():
    return yaml.safe_load((ROOT / "prefect.yaml").read_text())


def test_deployment_names_the_flow_schedule_pool_and_limit():
    from prefect.flows import load_flow_from_entrypoint

    doc = load()
    (dep,) = [d for d in doc["deployments"] if d["name"] == "monthly"]
    path, func = dep["entrypoint"].split(":")
    flow = load_flow_from_entrypoint(str(ROOT / path) + ":" + func)
    assert flow.name == "monthly-retrain"
    (sched,) = dep["schedules"]
    assert sched["cron"] == "0 3 1 * *" and sched["timezone"] == "UTC" and sched["active"] is True
    assert dep["work_pool"]["name"] == "pincode-process"
    assert dep["concurrency_limit"]["limit"] == 1 and dep["concurrency_limit"]["collision_strategy"] in (
        "ENQUEUE",
        "CANCEL_NEW",
    )
    params = inspect.signature(flow.fn).parameters
    assert set(dep["parameters"]) <= set(params) and params["month"].default is None
    step = doc["pull"][0]["prefect.deployments.steps.set_working_directory"]
    assert step["directory"] == "{{ $PINCODE_ROOT }}"


def test_production_runs_the_production_profile_and_the_demo_its_own():
    from pincode.core.config import load_section
    from pincode.registry.config import TrackingConfig
    from pincode.registry.gates import GateConfig

    deps = {d["name"]: d for d in load()["deployments"]}
    assert deps["monthly"]["parameters"]["profile"] == "production"
    assert deps["monthly-demo"]["parameters"]["profile"] == "demo" and not deps["monthly-demo"]["schedules"]
    assert load_section("production", "gates", GateConfig).unicycle_margin >= 0.05
    names = {p: load_section(p, "tracking", TrackingConfig).model_name for p in ("production", "demo")}
    assert names["production"] != names["demo"]  # demo versions never become production's champion
    assert "monthly-demo" in (ROOT / "infra" / "demo.sh").read_text()


def test_month_defaults_to_the_month_before_the_scheduled_start():
    utc = dt.timezone.utc
    assert previous_month(dt.datetime(2026, 12, 1, 3, 0, tzinfo=utc)) == "2026-11"
    assert previous_month(dt.datetime(2027, 1, 1, 3, 0, tzinfo=utc)) == "2026-12"
    # 00:30 on 1 March in UTC+2 is still February in UTC
    assert previous_month(dt.datetime(2026, 3, 1, 0, 30, tzinfo=dt.timezone(dt.timedelta(hours=2)))) == "2026-01"


@pytest.mark.slow
def test_prefect_deploy_registers_monthly_on_the_server(deployed):
    """``prefect deploy --all`` ran once for the session (the ``deployed`` fixture, exit 0)."""
    import asyncio

    services = deployed

    async def read():
        from prefect.client.orchestration import get_client
        from prefect.settings import PREFECT_API_URL, temporary_settings

        with temporary_settings(updates={PREFECT_API_URL: services.api_url}):
            async with get_client() as client:
                return [
                    await client.read_deployment_by_name(f"monthly-retrain/{n}") for n in ("monthly", "monthly-demo")
                ]

    dep, demo = asyncio.run(read())
    assert dep.parameters["profile"] == "production" and demo.parameters["profile"] == "demo" and not demo.schedules
    assert dep.work_pool_name == "pincode-process" and dep.entrypoint == "flows/monthly_retrain.py:monthly_retrain"
    (sched,) = dep.schedules
    assert sched.schedule.cron == "0 3 1 * *" and sched.schedule.timezone == "UTC" and sched.active
    assert dep.global_concurrency_limit is not None and dep.global_concurrency_limit.limit == 1
    assert str(dep.concurrency_options.collision_strategy).endswith("ENQUEUE")
    assert dep.pull_steps[0]["prefect.deployments.steps.set_working_directory"]["directory"] == "{{ $PINCODE_ROOT }}"

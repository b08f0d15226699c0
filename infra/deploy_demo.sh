#!/usr/bin/env bash
# The deploy step of `make demo` (infra/demo.sh): only deployment monthly-retrain/monthly-demo of
# prefect.yaml (profile demo, its own registered model, no schedule) onto the Prefect server at
# $PREFECT_API_URL. Production's `monthly` and its monthly cron are not deployed; if an earlier
# `prefect deploy --all` left `monthly-retrain/monthly` on this server, its schedules are paused, so
# the demo's worker never starts a production retrain at 03:00 on the 1st. Deploy production with
# `prefect --no-prompt deploy --name monthly` (or `--all`) from the repo root (docs/operations.md §3).
#
# Settings (environment): PREFECT_API_URL (`eval "$(bash infra/services.sh env)"`), PINCODE_VENV (.venv).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="${PINCODE_VENV:-$ROOT/.venv}"

"$VENV/bin/prefect" --no-prompt deploy --name monthly-demo
"$VENV/bin/python" - <<'PY'
import asyncio

from prefect.client.orchestration import get_client
from prefect.exceptions import ObjectNotFound


async def main() -> None:
    async with get_client() as client:
        try:
            deployment = await client.read_deployment_by_name("monthly-retrain/monthly")
        except ObjectNotFound:
            return
        for schedule in deployment.schedules:
            if schedule.active:
                await client.update_deployment_schedule(deployment.id, schedule.id, active=False)
                print(f"paused schedule {schedule.schedule} of monthly-retrain/monthly (an earlier deploy --all)")


asyncio.run(main())
PY

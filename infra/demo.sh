#!/usr/bin/env bash
# `make demo`: services up, simulate the demo month, deploy monthly-demo (only: infra/deploy_demo.sh),
# run the monthly retrain through that deployment on the worker, follow it, print the ADE table, verdict,
# champion and UI addresses.
#
# Settings (environment): PINCODE_DEMO_PROFILE (demo), PINCODE_DATA (data), PINCODE_DEMO_SERVE
# (1: also serve the champion with `mlflow models serve` and ask it for a forecast), PINCODE_DEMO_TIMEOUT
# (seconds to follow the retrain, 3600), plus those of
# infra/services.sh (ports, state folder). `make down` stops the services.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PROFILE="${PINCODE_DEMO_PROFILE:-demo}"
DATA="${PINCODE_DATA:-data}"
SERVE="${PINCODE_DEMO_SERVE:-1}"
PY="${PINCODE_VENV:-$ROOT/.venv}/bin/python"
STATE="${PINCODE_STATE_DIR:-$ROOT/.state}"
mkdir -p "$STATE"
TIMINGS="$STATE/demo-timings.txt"
: >"$TIMINGS"

t0=$SECONDS
t_stage=$SECONDS
stage() {  # stage NAME: record the time since the previous mark
  local now=$SECONDS
  printf '%-22s %5ds\n' "$1" "$((now - t_stage))" | tee -a "$TIMINGS"
  t_stage=$now
}
say() { echo; echo "== $*"; }

say "services (Prefect server, worker, MLflow server)"
bash infra/services.sh start
eval "$(bash infra/services.sh env)"
stage "services"

MONTH="$("$PY" -c "
from pincode.core.config import load_section
from pincode.sim.config import SimConfig
print(load_section('$PROFILE', 'simulate', SimConfig).start[:7])")"
MODEL="$("$PY" -c "
from pincode.core.config import load_section
from pincode.registry.config import TrackingConfig
print(load_section('$PROFILE', 'tracking', TrackingConfig).model_name)")"

say "simulate the $PROFILE profile's fleet ($MONTH)"
if compgen -G "$DATA/source/poses/*" >/dev/null; then
  echo "reusing the pose logs in $DATA/source/poses (delete them to simulate again)"
else
  "$ROOT/.venv/bin/pincode" simulate --profile "$PROFILE" --out "$DATA/source"
fi
stage "simulate"

say "deploy (prefect.yaml: only monthly-retrain/monthly-demo, unscheduled, on pool pincode-process; not production's cron)"
bash infra/deploy_demo.sh >"$STATE/deploy.log" 2>&1 || { cat "$STATE/deploy.log"; exit 1; }
grep -E "Deployment '.*' successfully|paused schedule" "$STATE/deploy.log" || true
stage "deploy"

say "prefect deployment run 'monthly-retrain/monthly-demo' -p month=$MONTH -p profile=$PROFILE (followed until it finishes)"
echo "(the demo deployment: profile $PROFILE, registered model $MODEL; production's 'monthly' runs profile production)"
set +e
prefect deployment run 'monthly-retrain/monthly-demo' -p "month=$MONTH" -p "profile=$PROFILE" -p "data_root=$DATA" \
  -p "source=$DATA/source/poses" 2>&1 | tee "$STATE/retrain.log"
trigger_rc=${PIPESTATUS[0]}
FLOW_RUN_ID="$(grep -oE 'UUID: [0-9a-f-]{36}' "$STATE/retrain.log" | head -1 | cut -d' ' -f2 || true)"
if [[ $trigger_rc -ne 0 || -z "$FLOW_RUN_ID" ]]; then
  echo "prefect deployment run did not start a flow run (exit $trigger_rc); see above" >&2
  exit 1
fi
# The follower prints each stage's state changes and the run's log lines worth reading (the stages'
# progress and ETA, their summaries, warnings), never heartbeats; the same lines are the run's logs in
# the Prefect UI. Exit status 0 when the run Completed, 1 otherwise, 3 when PINCODE_DEMO_TIMEOUT passed.
echo "following flow run $FLOW_RUN_ID (python -m flows.follow): stage, progress and ETA from its logs"
"$PY" -m flows.follow "$FLOW_RUN_ID" --timeout "${PINCODE_DEMO_TIMEOUT:-3600}" 2>&1 | tee -a "$STATE/retrain.log"
run_rc=${PIPESTATUS[0]}
set -e
stage "monthly retrain"
STATE_NAME="$("$PY" - "$FLOW_RUN_ID" <<'EOF'
import asyncio, sys
from prefect.client.orchestration import get_client
async def main(run_id):
    async with get_client() as c:
        return (await c.read_flow_run(run_id)).state.name
print(asyncio.run(main(sys.argv[1])) if sys.argv[1] else "unknown")
EOF
)"
if [[ "$STATE_NAME" != "Completed" || $run_rc -ne 0 ]]; then
  echo "monthly-retrain ended in state $STATE_NAME (exit $run_rc); worker log: $STATE/worker.log" >&2
  tail -n 40 "$STATE/worker.log" >&2 || true
  exit 1
fi

say "result"
REPORT="$(ls -t "$DATA"/retrains/"$MONTH"-*/retrain_report.md 2>/dev/null | head -1 || true)"
[[ -n "$REPORT" ]] && cat "$REPORT"
"$ROOT/.venv/bin/pincode" registry status --model "$MODEL"

if [[ "$SERVE" == "1" ]]; then
  say "mlflow models serve -m models:/$MODEL@champion (one forecast request)"
  if "$ROOT/.venv/bin/pincode" registry status --model "$MODEL" --json - | "$PY" -c "import json,sys; sys.exit(0 if 'champion' in json.load(sys.stdin)['aliases'] else 1)"; then
    "$PY" infra/serve_check.py --model-uri "models:/$MODEL@champion" --log "$STATE/serve.log"
  else
    echo "no champion yet (the gate rejected this version), nothing to serve"
  fi
  stage "serve check"
fi

say "where to look"
echo "Prefect UI   http://${PINCODE_HOST:-127.0.0.1}:${PREFECT_PORT:-4200}/runs/flow-run/$FLOW_RUN_ID"
echo "MLflow UI    $MLFLOW_TRACKING_URI/#/models/$MODEL"
echo "report       $REPORT"
echo "stop with    make down"
echo
echo "wall time by stage (also in $TIMINGS):"
cat "$TIMINGS"
printf '%-22s %5ds\n' "total" "$((SECONDS - t0))" | tee -a "$TIMINGS"

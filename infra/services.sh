#!/usr/bin/env bash
# Local services for pincode, as real processes on loopback (issue 7):
#   Prefect server, a Prefect process worker (pool pincode-process), an MLflow tracking server
#   (SQLite backend, local artifact root). Pid files and logs live under the state folder.
#
#   bash infra/services.sh start | stop | status | env
#
# Settings (environment, with defaults):
#   PINCODE_STATE_DIR   .state              pid files, logs, Prefect home, MLflow store
#   PINCODE_HOST        127.0.0.1           bind address (keep loopback; see docs/operations.md)
#   PREFECT_PORT        4200                Prefect server port -> PREFECT_API_URL
#   MLFLOW_PORT         5000                MLflow server port  -> MLFLOW_TRACKING_URI
#   PINCODE_POOL        pincode-process     work pool the worker serves
#   PINCODE_VENV        .venv               Python environment the servers and flow runs use
#   PINCODE_START_TIMEOUT 180               seconds to wait for each health check
# `env` prints export lines: `eval "$(bash infra/services.sh env)"`.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
STATE="${PINCODE_STATE_DIR:-$ROOT/.state}"
mkdir -p "$STATE" && STATE="$(cd "$STATE" && pwd)"
HOST="${PINCODE_HOST:-127.0.0.1}"
PREFECT_PORT="${PREFECT_PORT:-4200}"
MLFLOW_PORT="${MLFLOW_PORT:-5000}"
POOL="${PINCODE_POOL:-pincode-process}"
VENV="${PINCODE_VENV:-$ROOT/.venv}"
VENV="$(cd "$VENV" && pwd)"
TIMEOUT="${PINCODE_START_TIMEOUT:-180}"

export PINCODE_ROOT="$ROOT"
export PREFECT_HOME="$STATE/prefect"
export PREFECT_API_URL="http://$HOST:$PREFECT_PORT/api"
export MLFLOW_TRACKING_URI="http://$HOST:$MLFLOW_PORT"
export PREFECT_SERVER_ANALYTICS_ENABLED=false
export PREFECT_RESULTS_LOCAL_STORAGE_PATH="$STATE/prefect-results"
# results are JSON by default too (every persisting task also says so; flows/caching.py never decodes another kind)
export PREFECT_RESULTS_DEFAULT_SERIALIZER=json
export PREFECT_LOGGING_EXTRA_LOGGERS=pincode
export PATH="$VENV/bin:$PATH"
# MLflow's job runner (GenAI jobs, trace rollups: huey consumers, 6+ processes importing mlflow, ~20 s of
# CPU at every start on 2 cores) serves nothing pincode uses: the tracking server runs without it.
export MLFLOW_SERVER_ENABLE_JOB_EXECUTION=false
# no MLflow telemetry: its client churns an os.environ key from a thread (a KeyError in a process that
# iterates os.environ meanwhile), and a loopback deployment has nowhere to send it
export MLFLOW_DISABLE_TELEMETRY="${MLFLOW_DISABLE_TELEMETRY:-true}"
# The security middleware of MLflow allows only localhost; keep it that way unless documented otherwise.

log() { echo "[services] $*"; }

pidfile() { echo "$STATE/$1.pid"; }

alive() {  # alive NAME: the recorded process group is running
  local f; f="$(pidfile "$1")"
  [[ -f "$f" ]] && kill -0 "$(cat "$f")" 2>/dev/null
}

healthy() {  # healthy NAME: the service answers its health check
  case "$1" in
    prefect) curl -sf --max-time 5 "$PREFECT_API_URL/health" >/dev/null ;;
    mlflow) curl -sf --max-time 5 "$MLFLOW_TRACKING_URI/health" >/dev/null ;;
    worker) alive worker && grep -q "started" "$STATE/worker.log" 2>/dev/null ;;
  esac
}

launch() {  # launch NAME CMD...: start CMD in its own session (so stop can end its children)
  local name="$1"; shift
  if alive "$name"; then log "$name already running (pid $(cat "$(pidfile "$name")"))"; return 0; fi
  setsid "$@" >>"$STATE/$name.log" 2>&1 < /dev/null &
  echo $! >"$(pidfile "$name")"
  log "$name started (pid $!, log $STATE/$name.log)"
}

wait_healthy() {  # wait_healthy NAME: poll the health check until TIMEOUT
  local name="$1" t0=$SECONDS
  until healthy "$name"; do
    if ! alive "$name"; then log "$name died; last log lines:"; tail -n 30 "$STATE/$name.log" >&2 || true; return 1; fi
    if (( SECONDS - t0 > TIMEOUT )); then log "$name not healthy after ${TIMEOUT}s; last log lines:"; tail -n 30 "$STATE/$name.log" >&2 || true; return 1; fi
    sleep 1
  done
  log "$name healthy after $((SECONDS - t0))s"
}

port_free() {  # port_free PORT: nothing listens on HOST:PORT
  ! (exec 3<>"/dev/tcp/$HOST/$1") 2>/dev/null
}

start() {
  mkdir -p "$PREFECT_HOME" "$PREFECT_RESULTS_LOCAL_STORAGE_PATH" "$STATE/mlflow/artifacts"
  for pair in "prefect:$PREFECT_PORT" "mlflow:$MLFLOW_PORT"; do
    local name="${pair%%:*}" port="${pair##*:}"
    if ! alive "$name" && ! port_free "$port"; then
      log "port $HOST:$port is taken by another process; set ${name^^}_PORT to a free port"; exit 1
    fi
  done
  launch prefect "$VENV/bin/prefect" server start --host "$HOST" --port "$PREFECT_PORT"
  launch mlflow "$VENV/bin/mlflow" server \
    --backend-store-uri "sqlite:///$STATE/mlflow/mlflow.db" \
    --artifacts-destination "$STATE/mlflow/artifacts" \
    --host "$HOST" --port "$MLFLOW_PORT" --workers 1 \
    --uvicorn-opts "--timeout-keep-alive 120"   # uvicorn's 5 s default races a client's kept-alive create call
  wait_healthy prefect
  "$VENV/bin/prefect" work-pool inspect "$POOL" >/dev/null 2>&1 \
    || "$VENV/bin/prefect" work-pool create "$POOL" --type process >/dev/null
  launch worker "$VENV/bin/prefect" worker start --pool "$POOL" --type process --name "pincode-worker-$(hostname)"
  wait_healthy mlflow
  wait_healthy worker
  write_env
  log "Prefect UI  http://$HOST:$PREFECT_PORT"
  log "MLflow UI   $MLFLOW_TRACKING_URI"
}

signal_one() {  # signal_one NAME SIGNAL: signal the recorded process group (if running)
  local f; f="$(pidfile "$1")"
  [[ -f "$f" ]] || return 0
  kill "-$2" -- "-$(cat "$f")" 2>/dev/null || kill "-$2" "$(cat "$f")" 2>/dev/null || true
}

stop() {
  # The worker first (a process worker stops cleanly on SIGINT; SIGTERM can leave it lingering),
  # then both servers together; whatever is still up after 15 s is killed.
  signal_one worker INT
  for _ in $(seq 1 20); do alive worker || break; sleep 0.5; done
  signal_one mlflow TERM
  signal_one prefect TERM
  for name in worker mlflow prefect; do
    local f; f="$(pidfile "$name")"
    [[ -f "$f" ]] || continue
    for _ in $(seq 1 30); do alive "$name" || break; sleep 0.5; done
    if alive "$name"; then signal_one "$name" KILL; fi
    log "$name stopped (pid $(cat "$f"))"
    rm -f "$f"
  done
}

status() {
  local rc=0
  for name in prefect mlflow worker; do
    if alive "$name" && healthy "$name"; then
      log "$name: up (pid $(cat "$(pidfile "$name")"))"
    elif alive "$name"; then
      log "$name: running but not healthy (pid $(cat "$(pidfile "$name")"))"; rc=1
    else
      log "$name: down"; rc=1
    fi
  done
  log "PREFECT_API_URL=$PREFECT_API_URL MLFLOW_TRACKING_URI=$MLFLOW_TRACKING_URI"
  return $rc
}

print_env() {
  cat <<EOF
export PINCODE_ROOT="$PINCODE_ROOT"
export PREFECT_HOME="$PREFECT_HOME"
export PREFECT_API_URL="$PREFECT_API_URL"
export MLFLOW_TRACKING_URI="$MLFLOW_TRACKING_URI"
export PREFECT_SERVER_ANALYTICS_ENABLED=false
export MLFLOW_DISABLE_TELEMETRY="$MLFLOW_DISABLE_TELEMETRY"
export PREFECT_RESULTS_LOCAL_STORAGE_PATH="$PREFECT_RESULTS_LOCAL_STORAGE_PATH"
export PREFECT_RESULTS_DEFAULT_SERIALIZER=json
export PREFECT_LOGGING_EXTRA_LOGGERS=pincode
export PATH="$VENV/bin:\$PATH"
EOF
}

write_env() { print_env >"$STATE/env.sh"; }

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  env) print_env ;;
  *) echo "usage: $0 start|stop|status|env" >&2; exit 64 ;;
esac

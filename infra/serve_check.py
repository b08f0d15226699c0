"""Serve a registered forecaster with ``mlflow models serve`` and ask it for one forecast.

    python infra/serve_check.py --model-uri models:/pincode-forecaster@champion [--robots 10] [--steps 61]

Starts ``mlflow models serve --env-manager local`` on a free loopback port (the venv's ``bin`` on
``PATH``: the scoring server shells out to ``uvicorn``), waits for ``/ping``, POSTs a request of stacked
tables (``initial``, ``controls`` and ``history`` rows: robots driving at constant ``v``, ``omega``),
prints a one-line summary, optionally writes the request and response to ``--out``, and stops the
server. The tracking server comes from ``$MLFLOW_TRACKING_URI``. Exit status 0 on a good answer.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


HISTORY_S = 300
"""Seconds of each robot's past in the request (a model with ``[model] history_s`` reads up to this; others ignore
it)."""


def request_frame(robots: int, steps: int) -> dict:
    """A ``dataframe_split`` request of stacked tables (the operator's door, DESIGN §2 names).

    Robot ``r`` (``robot_id`` ``r<r>``) starts at (3r, 0) heading +y with ``v = 0.5 + 0.1 r`` m/s and
    ``omega = 0.05`` rad/s over ``steps`` 1 Hz steps; its ``history`` is the ``HISTORY_S`` seconds
    before the start driving straight up to it at the same ``v``.
    """
    columns = ["table", "robot_id", "step", "x", "y", "theta", "v", "omega"]
    rows = []
    for r in range(robots):
        v = 0.5 + 0.1 * r
        rows.append(["initial", f"r{r}", None, 3.0 * r, 0.0, math.pi / 2, None, None])
        rows += [["controls", f"r{r}", k, None, None, None, v, 0.05] for k in range(steps)]
        rows += [["history", f"r{r}", k, 3.0 * r, v * k, math.pi / 2, v, 0.0] for k in range(-HISTORY_S, 0)]
    return {"dataframe_split": {"columns": columns, "data": rows}, "params": {"dt_s": 1.0}}


def wait_ready(port: int, proc: subprocess.Popen, timeout_s: float) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if proc.poll() is not None:
            raise RuntimeError(f"mlflow models serve exited with status {proc.returncode}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/ping", timeout=2) as r:
                if r.status == 200:
                    return
        except (urllib.error.URLError, OSError):
            pass
        time.sleep(1)
    raise RuntimeError(f"mlflow models serve not ready after {timeout_s:.0f} s")


def invoke(port: int, body: dict) -> dict:
    req = urllib.request.Request(
        f"http://127.0.0.1:{port}/invocations",
        data=json.dumps(body).encode(),
        headers={"Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model-uri", default="models:/pincode-forecaster@champion")
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--steps", type=int, default=61)
    ap.add_argument("--timeout", type=float, default=240.0, help="seconds to wait for the server")
    ap.add_argument("--out", type=Path, default=None, help="write request.json and response.json here")
    ap.add_argument("--log", type=Path, default=None, help="server log file (default: discard)")
    args = ap.parse_args(argv)

    port = free_port()
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    log = open(args.log, "ab") if args.log else subprocess.DEVNULL
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [
            str(Path(sys.executable).parent / "mlflow"),
            "models",
            "serve",
            "-m",
            args.model_uri,
            "--env-manager",
            "local",
            "--host",
            "127.0.0.1",
            "-p",
            str(port),
        ],
        env=env,
        stdout=log,
        stderr=log,
        start_new_session=True,
    )
    try:
        wait_ready(port, proc, args.timeout)
        ready_s = time.monotonic() - t0
        body = request_frame(args.robots, args.steps)
        answer = invoke(port, body)
        preds = answer.get("predictions", [])
        if len(preds) != args.robots * args.steps:
            print(f"serve-check: expected {args.robots * args.steps} rows, got {len(preds)}", file=sys.stderr)
            return 1
        last = [p for p in preds if p["step"] == args.steps - 1][0]
        print(
            f"serve-check: {args.model_uri} answered {len(preds)} poses ({args.robots} robots x {args.steps} steps) "
            f"after {ready_s:.0f} s start-up; robot 0 at t={args.steps - 1}s: x={last['x']:.2f} y={last['y']:.2f} m"
        )
        if args.out:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "request.json").write_text(json.dumps(body))
            (args.out / "response.json").write_text(json.dumps(answer))
        return 0
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=20)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(proc.pid, signal.SIGKILL)


if __name__ == "__main__":
    sys.exit(main())

"""Alerts of the unattended retrain (issue 29): a failed, crashed or timed-out run and a rejected
challenger each leave a line in the profile's alerts file, a ``retrain-alert`` Markdown artifact on
the run and, when set, a POST to the profile's webhook.

Fast: ``pincode.retrain.alerts`` on its own (config validation, the JSON line, the Markdown, a webhook on a
loopback HTTP server that answers or fails). Slow, on the session's real Prefect and MLflow servers:
``monthly-retrain`` failing on a month with no logs (its ``on_failure`` hook; the ``on_crashed`` hook
on the same run), then one tiny retrain rejected by the gate and its rerun whose training stage runs
past ``[timeouts] train_stage_s`` and fails the run instead of hanging.
"""

from __future__ import annotations

import asyncio
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from pincode.core.errors import ConfigError, DataError
from pincode.retrain.alerts import Alert, AlertConfig, alert_markdown, read_alerts, write_alert
from tests.flows.tiny import MONTH, write_profile, write_source

MODEL = "pincode-forecaster-alerts"


class _Hook(BaseHTTPRequestHandler):
    def do_POST(self):  # noqa: N802 - http.server's name
        body = self.rfile.read(int(self.headers["Content-Length"]))
        self.server.received.append((self.path, self.headers["Content-Type"], json.loads(body)))  # type: ignore[attr-defined]
        self.send_response(self.server.status)  # type: ignore[attr-defined]
        self.end_headers()

    def log_message(self, *args):
        pass


@pytest.fixture
def webhook():
    """A loopback HTTP server that records each POST (``.received``) and answers ``.status``."""
    server = ThreadingHTTPServer(("127.0.0.1", 0), _Hook)
    server.received, server.status = [], 204  # type: ignore[attr-defined]
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        server.server_close()


def _url(server, token="s3cret"):
    return f"http://127.0.0.1:{server.server_port}/hook?token={token}"


def _alert(**kw):
    base = dict(kind="run-failed", summary="monthly-retrain 2026-01 failed (Failed): DataError: x", flow_run_id="f-1")
    return Alert(**{**base, **kw})


@pytest.mark.parametrize(
    "values, match",
    [
        ({"file": ""}, r"alerts.file must name a file"),
        ({"webhook_url": "ftp://example.org/x"}, r"webhook_url must be an http:// or https:// URL"),
        ({"webhook_url": "http://"}, r"with a host"),
        ({"webhook_timeout_s": 0}, r"webhook_timeout_s must be in \(0, 120\]"),
        ({"webhook_timeout_s": "10"}, r"webhook_timeout_s must be a number"),
    ],
)
def test_a_bad_alerts_table_fails_with_the_key(values, match):
    with pytest.raises(ConfigError, match=match):
        AlertConfig(**values)


def test_the_profiles_write_alerts_under_the_state_folder():
    from pincode.settings import Settings

    for profile in ("demo", "production"):
        assert Settings.load(profile).alerts == AlertConfig(file=".state/alerts.jsonl")


def test_an_alert_is_one_json_line_and_the_same_json_posted(tmp_path, webhook):
    cfg = AlertConfig(file=str(tmp_path / "deep" / "alerts.jsonl"), webhook_url=_url(webhook))
    first = _alert(details="Traceback ...\n" + "x" * 5000, extra={"version": "3"})
    delivery = write_alert(cfg, first)
    write_alert(cfg, _alert(kind="gate-reject", summary="rejected"))
    lines = (tmp_path / "deep" / "alerts.jsonl").read_text().splitlines()
    assert len(lines) == 2 and json.loads(lines[0]) == first.to_dict()
    assert delivery.file == tmp_path / "deep" / "alerts.jsonl"
    assert delivery.webhook_status == 204 and not delivery.errors
    assert len(first.details) == 4000 and first.details.endswith("...")
    (path, ctype, body), _ = webhook.received
    assert path == "/hook?token=s3cret" and ctype == "application/json" and body == first.to_dict()
    assert [a["kind"] for a in read_alerts(cfg.file)] == ["run-failed", "gate-reject"]


def test_a_failing_webhook_never_raises_and_the_line_is_still_written(tmp_path, webhook):
    webhook.status = 500
    cfg = AlertConfig(file=str(tmp_path / "alerts.jsonl"), webhook_url=_url(webhook), webhook_timeout_s=2)
    delivery = write_alert(cfg, _alert())
    assert delivery.webhook_status == 500 and "HTTP 500" in delivery.errors[0]
    assert "s3cret" not in delivery.errors[0]  # a token in the URL stays out of logs
    port = webhook.server_port
    webhook.shutdown()
    webhook.server_close()
    gone = write_alert(
        AlertConfig(file=cfg.file, webhook_url=f"http://127.0.0.1:{port}/x", webhook_timeout_s=2), _alert()
    )
    assert gone.webhook_status is None and "URLError" in gone.errors[0]
    unwritable = write_alert(AlertConfig(file=str(tmp_path / "alerts.jsonl" / "sub")), _alert())
    assert unwritable.file is None and "alerts file" in unwritable.errors[0]
    assert len(read_alerts(cfg.file)) == 2


def test_the_retrain_has_the_hooks_and_evaluate_and_register_the_reject_task():
    import inspect

    from flows.alerts import gate_reject_alert, on_run_crashed, on_run_failed
    from flows.evaluate_register import evaluate_and_register
    from flows.monthly_retrain import monthly_retrain

    assert monthly_retrain.on_failure_hooks == [on_run_failed] and monthly_retrain.on_crashed_hooks == [on_run_crashed]
    assert gate_reject_alert.name == "gate-reject-alert"
    assert "gate_reject_alert(decision" in inspect.getsource(evaluate_and_register.fn)


def test_the_markdown_names_the_run_the_facts_and_the_details():
    md = alert_markdown(
        _alert(flow_run_name="clever-fox", month="2026-01", details="DataError: no | rows", url="http://ui/run")
    )
    assert md.startswith("# Retrain failed\n") and "monthly-retrain 2026-01 failed" in md
    assert "| flow run | clever-fox (`f-1`) |" in md and "| Prefect UI | http://ui/run |" in md
    assert "```\nDataError: no | rows\n```" in md
    assert alert_markdown(_alert(kind="gate-reject")).startswith("# Challenger rejected")


# --- on the session's servers ---------------------------------------------------------------------


def _run(coro):
    return asyncio.run(coro)


async def _artifacts(flow_run_ids):
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterFlowRunId, ArtifactFilterKey

    async with get_client() as client:
        return await client.read_artifacts(
            artifact_filter=ArtifactFilter(
                key=ArtifactFilterKey(any_=["retrain-alert"]), flow_run_id=ArtifactFilterFlowRunId(any_=flow_run_ids)
            )
        )


async def _flow_run(flow_run_id):
    from prefect.client.orchestration import get_client

    async with get_client() as client:
        return await client.read_flow_run(flow_run_id)


async def _latest_task_run(name):
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import TaskRunFilter, TaskRunFilterName
    from prefect.client.schemas.sorting import TaskRunSort

    async with get_client() as client:
        runs = await client.read_task_runs(
            task_run_filter=TaskRunFilter(name=TaskRunFilterName(like_=name)), sort=TaskRunSort.EXPECTED_START_TIME_DESC
        )
        return runs[0]


def _retrain(tmp_path, profile, source):
    from flows.monthly_retrain import monthly_retrain

    return monthly_retrain(month=MONTH, source=str(source), profile=str(profile), data_root=str(tmp_path / "data"))


@pytest.mark.slow
def test_a_failed_run_alerts_through_its_hooks(on_services, tmp_path, webhook):
    from prefect.states import Crashed

    from flows.alerts import on_run_crashed
    from flows.monthly_retrain import monthly_retrain

    empty = tmp_path / "no-logs"
    empty.mkdir()
    profile = write_profile(tmp_path / "tiny.toml", model_name=MODEL, alerts={"webhook_url": _url(webhook)})
    with pytest.raises(DataError, match="no pose records"):
        _retrain(tmp_path, profile, empty)
    (line,) = read_alerts(tmp_path / "alerts.jsonl")
    run = _run(_flow_run(line["flow_run_id"]))
    assert run.state.is_failed() and run.name == line["flow_run_name"] and line["state"] == run.state.name
    assert line["kind"] == "run-failed" and line["month"] == MONTH and line["profile"] == str(profile)
    assert line["details"] == run.state.message and line["summary"].startswith(f"monthly-retrain {MONTH} failed")
    assert line["url"] and line["flow_run_id"] in line["url"]
    (artifact,) = _run(_artifacts([run.id]))
    assert "# Retrain failed" in artifact.data and line["flow_run_id"] in artifact.data
    assert [body for _, _, body in webhook.received] == [line]

    # Crashed (killed, interrupted): Prefect calls on_crashed, maybe after the run's context is gone
    on_run_crashed(monthly_retrain, run, Crashed(message="Execution was interrupted by SIGTERM"))
    crashed = read_alerts(tmp_path / "alerts.jsonl")[1]
    assert crashed["kind"] == "run-crashed" and crashed["state"] == "Crashed"
    assert "interrupted by SIGTERM" in crashed["details"] and crashed["flow_run_id"] == line["flow_run_id"]
    assert any("# Retrain crashed" in a.data for a in _run(_artifacts([run.id])))


@pytest.mark.slow
def test_a_rejected_challenger_and_a_stage_past_its_limit_alert(on_services, tmp_path):
    source = write_source(tmp_path / "source", robots=3, minutes=8)
    rejected = _retrain(tmp_path, write_profile(tmp_path / "tiny.toml", model_name=MODEL), source)
    assert rejected["verdict"] == "reject"
    (line,) = read_alerts(tmp_path / "alerts.jsonl")
    assert line["kind"] == "gate-reject" and line["month"] == MONTH and line["state"] == "Completed"
    assert line["details"] == rejected["reason"] and line["extra"]["version"] == rejected["version"]
    assert line["extra"]["report"] == rejected["report"] and line["extra"]["mlflow_run_id"] == rejected["run_id"]
    run = _run(_flow_run(line["flow_run_id"]))
    assert run.parent_task_run_id is None and run.state.is_completed()  # the monthly-retrain run itself
    artifacts = [a for a in _run(_artifacts(None)) if a.data and rejected["reason"] in a.data]
    assert artifacts and "# Challenger rejected" in artifacts[0].data

    # a stage that runs past [timeouts] train_stage_s fails the run (not retried) instead of holding the slot
    # other budgets than the first run's (no stage is a cache hit of it), far too long for the limit on any machine
    slow = write_profile(
        tmp_path / "slow.toml", steps=2000, ae_steps=2000, model_name=MODEL, timeouts={"train_stage_s": 0.5}
    )
    with pytest.raises(Exception, match="(?i)timed? ?out"):
        _retrain(tmp_path, slow, source)
    timed_out = read_alerts(tmp_path / "alerts.jsonl")[1]
    assert timed_out["kind"] == "run-failed" and "0.5 second" in timed_out["details"]
    # the first training stage (the autoencoder) is the one past its limit, and it was not retried
    stages = [_run(_latest_task_run(name)) for name in ("train-autoencoder", "train-cde")]
    # TimedOut, or RolledBack when Prefect's transaction records the failure after the timeout
    timed = [t for t in stages if t.state.name in ("TimedOut", "RolledBack")]
    assert len(timed) == 1 and timed[0].run_count == 1, [(t.name, t.state.name) for t in stages]
    assert _run(_artifacts([timed_out["flow_run_id"]]))

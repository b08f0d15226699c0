"""Alerts of the monthly retrain in Prefect: the failure and crash hooks, and the gate-reject task.

``monthly-retrain`` runs :func:`on_run_failed` when it ends ``Failed`` (also ``TimedOut``: a stage past
its ``[timeouts]`` limit) and :func:`on_run_crashed` when it ends ``Crashed``; ``evaluate-and-register``
runs the task ``gate-reject-alert`` when the gate rejects the challenger. Each builds a
``pincode.retrain.alerts.Alert``, which the library appends to the profile's alerts file (``[alerts] file``)
and POSTs to its webhook (``[alerts] webhook_url``), and publishes it here as the Markdown artifact
``retrain-alert`` of the run. A hook never raises: Prefect would log it and carry on anyway, and the
run's own state must stay what it was.
"""

from __future__ import annotations

import dataclasses
import logging
import uuid
from typing import Any

from prefect import task
from prefect.cache_policies import NO_CACHE

from flows.pinned import Profile, profile_name, settings_of
from pincode.retrain.alerts import Alert, AlertConfig, AlertKind, Delivery, alert_markdown, write_alert

ARTIFACT_KEY = "retrain-alert"
"""Key of the Markdown artifact of every alert (the Artifacts page of the Prefect UI lists them by key)."""

log = logging.getLogger("pincode.flows.alerts")


def _alert_config(profile: str) -> tuple[AlertConfig, str | None]:
    """The profile's ``[alerts]``; the defaults and why when the profile itself cannot be loaded (a bad
    profile is a reason for a run to fail, and its alert must still be written)."""
    from pincode.settings import Settings

    try:
        return Settings.load(profile).alerts, None
    except Exception as exc:  # noqa: BLE001 - any failure to load falls back to the default file
        return AlertConfig(), f"profile {profile!r} could not be loaded ({exc}); the default [alerts] apply"


def _ui_url(flow_run_id: str) -> str | None:
    try:
        from prefect.utilities.urls import url_for

        return url_for("flow-run", obj_id=flow_run_id)
    except Exception:  # noqa: BLE001 - a link is a nicety
        return None


def publish(alert: Alert, config: AlertConfig) -> Delivery:
    """Write ``alert`` (file, webhook: ``pincode.retrain.alerts.write_alert``) and create its ``retrain-alert``
    Markdown artifact, on the current flow or task run, else on the alert's flow run."""
    delivery = write_alert(config, alert)
    markdown = alert_markdown(alert)
    if delivery.errors:
        markdown += "\n" + "\n".join(f"- not delivered: {error}" for error in delivery.errors) + "\n"
    _artifact(markdown, alert)
    return delivery


def _artifact(markdown: str, alert: Alert) -> None:
    from prefect.artifacts import create_markdown_artifact
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.actions import ArtifactCreate
    from prefect.context import FlowRunContext, TaskRunContext

    description = f"{alert.kind}: {alert.summary}"[:500]
    if FlowRunContext.get() is not None or TaskRunContext.get() is not None:
        create_markdown_artifact(markdown=markdown, key=ARTIFACT_KEY, description=description)
        return
    # a crash hook may run after the run's context is gone: create it on the alert's flow run by id
    with get_client(sync_client=True) as client:
        client.create_artifact(
            ArtifactCreate(
                type="markdown",
                key=ARTIFACT_KEY,
                description=description,
                data=markdown,
                flow_run_id=uuid.UUID(alert.flow_run_id),
            )
        )


def _month(parameters: dict[str, Any], flow_run: Any) -> str | None:
    month = parameters.get("month")
    if month:
        return str(month)
    when = getattr(flow_run, "expected_start_time", None) or getattr(flow_run, "start_time", None)
    if when is None:
        return None
    from pincode.core.months import previous_month

    return previous_month(when)  # what the run retrained: the month before its scheduled start


def state_alert(kind: AlertKind, flow: Any, flow_run: Any, state: Any) -> Alert:
    """The alert of ``flow_run`` ending in ``state`` (a Prefect flow hook's three arguments)."""
    parameters = dict(getattr(flow_run, "parameters", None) or {})
    month = _month(parameters, flow_run)
    message = (getattr(state, "message", None) or "").strip()
    first = message.splitlines()[0] if message else "no message"
    verb = "crashed" if kind == "run-crashed" else "failed"
    run_id = str(flow_run.id)
    return Alert(
        kind=kind,
        summary=f"{flow.name} {month or ''} {verb} ({state.name}): {first}"[:300].replace("  ", " "),
        flow_run_id=run_id,
        flow_run_name=str(getattr(flow_run, "name", "") or ""),
        state=str(state.name),
        month=month,
        profile=str(parameters.get("profile", "")),
        details=message,
        url=_ui_url(run_id),
    )


def _on_state(kind: AlertKind, flow: Any, flow_run: Any, state: Any) -> None:
    try:
        alert = state_alert(kind, flow, flow_run, state)
        config, note = _alert_config(alert.profile or "demo")
        if note:
            alert = dataclasses.replace(alert, extra={**alert.extra, "note": note})
        delivery = publish(alert, config)
        log.warning("alert %s written to %s: %s", kind, delivery.file, alert.summary)
    except Exception:  # noqa: BLE001 - a hook must never change how the run ended
        log.exception("the %s alert of flow run %s could not be written", kind, getattr(flow_run, "id", "?"))


def on_run_failed(flow: Any, flow_run: Any, state: Any) -> None:
    """``on_failure`` hook of ``monthly-retrain``: the run ended Failed (an error, or a ``[timeouts]`` limit)."""
    _on_state("run-failed", flow, flow_run, state)


def on_run_crashed(flow: Any, flow_run: Any, state: Any) -> None:
    """``on_crashed`` hook of ``monthly-retrain``: the run ended Crashed (killed, interrupted, out of memory)."""
    _on_state("run-crashed", flow, flow_run, state)


@task(name="gate-reject-alert", cache_policy=NO_CACHE)
def gate_reject_alert(decision: dict[str, Any], month: str | None, profile: Profile, run_id: str, report: str) -> dict:
    """Alert that the gate rejected the challenger (``decision``: the gate task's); where it went."""
    from prefect.runtime import flow_run

    root = str(flow_run.root_flow_run_id or flow_run.id)  # the monthly-retrain run when this is its sub-flow
    reason = str(decision.get("reason", ""))
    alert = Alert(
        kind="gate-reject",
        summary=f"monthly-retrain {month or ''}: challenger v{decision.get('version')} rejected: {reason}"[:300],
        flow_run_id=root,
        flow_run_name=str(flow_run.name or "") if root == str(flow_run.id) else "",
        state="Completed",
        month=month,
        profile=profile_name(profile),
        details=reason,
        url=_ui_url(root),
        extra={
            "version": decision.get("version"),
            "champion": decision.get("champion"),
            "mlflow_run_id": run_id,
            "report": report,
        },
    )
    delivery = publish(alert, settings_of(profile).alerts)
    return {
        "file": str(delivery.file) if delivery.file else None,
        "webhook_status": delivery.webhook_status,
        "errors": list(delivery.errors),
    }

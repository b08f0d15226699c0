"""Alerts of the unattended monthly retrain: a failed or crashed run, a challenger the gate rejected.

Each alert is one :class:`Alert` record, appended as one JSON line to the profile's alerts file
(``[alerts] file``) and, when ``[alerts] webhook_url`` is set, POSTed there as the same JSON. The
Markdown of :func:`alert_markdown` is what ``flows/`` publishes as the run's ``retrain-alert``
artifact (the library never talks to Prefect). Writing an alert never raises for a delivery
problem: the file or the webhook failing is logged (``pincode.retrain.alerts``) and reported in the
returned :class:`Delivery`, so an alert never hides the failure it reports.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import math
import os
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from pincode.core.config import require

KINDS = ("run-failed", "run-crashed", "gate-reject")
AlertKind = Literal["run-failed", "run-crashed", "gate-reject"]
MAX_DETAIL_CHARS = 4000
"""An alert's ``details`` is cut to this many characters (an exception message can be a whole log)."""

log = logging.getLogger("pincode.retrain.alerts")


@dataclass(frozen=True)
class AlertConfig:
    """Where a retrain's alerts go (profile table ``[alerts]``; docs/operations.md)."""

    file: str = ".state/alerts.jsonl"
    """JSON-lines file each alert is appended to, one object a line; relative to the working directory (on
    a worker: the checkout, set by ``prefect.yaml``'s pull step) unless absolute. Its folder is created."""

    webhook_url: str = ""
    """``http://`` or ``https://`` URL each alert is also POSTed to as JSON (``Content-Type:
    application/json``); empty for none. A profile is trusted configuration: the alert text (run name,
    error message, gate reason) goes to whatever this names."""

    webhook_timeout_s: float = 10.0
    """Seconds to wait for the webhook's answer; a slower or failing webhook is logged, never retried."""

    def __post_init__(self) -> None:
        require(
            isinstance(self.file, str) and self.file.strip() != "",
            f"alerts.file must name a file (e.g. '.state/alerts.jsonl'), got {self.file!r}",
        )
        require(isinstance(self.webhook_url, str), f"alerts.webhook_url must be a string, got {self.webhook_url!r}")
        if self.webhook_url:
            url = urllib.parse.urlsplit(self.webhook_url)
            require(
                url.scheme in ("http", "https") and bool(url.hostname),
                f"alerts.webhook_url must be an http:// or https:// URL with a host, got {self.webhook_url!r} "
                f"(leave it empty for no webhook)",
            )
        timeout = self.webhook_timeout_s
        require(
            isinstance(timeout, (int, float)) and not isinstance(timeout, bool) and math.isfinite(timeout),
            f"alerts.webhook_timeout_s must be a number of seconds, got {timeout!r}",
        )
        require(0 < timeout <= 120, f"alerts.webhook_timeout_s must be in (0, 120] seconds, got {timeout!r}")

    def path(self) -> Path:
        """The alerts file (relative to the working directory unless absolute)."""
        return Path(self.file).expanduser()


@dataclass(frozen=True)
class Alert:
    """One alert: what happened to which run, in plain JSON-able fields."""

    kind: AlertKind
    """``run-failed`` (the run ended Failed, also TimedOut), ``run-crashed`` (Crashed: killed, out of
    memory, an interrupt) or ``gate-reject`` (the run completed; its challenger was not promoted)."""

    summary: str
    """One line for a human: ``monthly-retrain 2026-11 failed: DataError: ...``."""

    flow_run_id: str
    """The Prefect flow run (``prefect flow-run inspect ID``)."""

    flow_run_name: str = ""
    """Its generated name (``clever-fox``)."""

    state: str = ""
    """The run's state name (``Failed``, ``TimedOut``, ``Crashed``, ``Completed``)."""

    month: str | None = None
    """The month retrained (``YYYY-MM``), when known."""

    profile: str = ""
    """The profile of the run."""

    details: str = ""
    """The state's message or the gate's reason, cut to :data:`MAX_DETAIL_CHARS`."""

    url: str | None = None
    """The run in the Prefect UI, when the API knows its address."""

    extra: dict[str, Any] = field(default_factory=dict)
    """Kind-specific facts: the version, verdict, champion and report of a rejected challenger."""

    at: str = field(default_factory=lambda: dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"))
    """When the alert was written (UTC, ISO 8601)."""

    def __post_init__(self) -> None:
        require(self.kind in KINDS, f"alert kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if len(self.details) > MAX_DETAIL_CHARS:
            object.__setattr__(self, "details", self.details[: MAX_DETAIL_CHARS - 3] + "...")

    def to_dict(self) -> dict[str, Any]:
        """The alert as its JSON line holds it."""
        return asdict(self)


@dataclass(frozen=True)
class Delivery:
    """Where an alert went."""

    file: Path | None
    """The alerts file the line was appended to; None when that failed (see ``errors``)."""

    webhook_status: int | None = None
    """The webhook's HTTP status; None without a webhook or when it could not be reached."""

    errors: tuple[str, ...] = ()
    """What failed (the file, the webhook), one line each."""


TITLES = {"run-failed": "Retrain failed", "run-crashed": "Retrain crashed", "gate-reject": "Challenger rejected"}


def alert_markdown(alert: Alert) -> str:
    """The alert as Markdown (the ``retrain-alert`` artifact): title, summary, facts, details."""
    rows = [
        ("kind", alert.kind),
        ("month", alert.month or "-"),
        ("profile", alert.profile or "-"),
        ("flow run", f"{alert.flow_run_name} (`{alert.flow_run_id}`)" if alert.flow_run_name else alert.flow_run_id),
        ("state", alert.state or "-"),
        ("at", alert.at),
        *((k, str(v)) for k, v in sorted(alert.extra.items()) if v is not None),
    ]
    if alert.url:
        rows.append(("Prefect UI", alert.url))
    lines = [f"# {TITLES[alert.kind]}", "", alert.summary, "", "| | |", "| --- | --- |"]
    lines += [f"| {k} | {_cell(v)} |" for k, v in rows]
    if alert.details:
        lines += ["", "```", alert.details.replace("```", "'''"), "```"]
    return "\n".join(lines) + "\n"


def _cell(value: str) -> str:
    return value.replace("|", "\\|").replace("\n", " ")


def write_alert(config: AlertConfig, alert: Alert) -> Delivery:
    """Append ``alert`` to ``config``'s file and POST it to its webhook (if any); never raises for either."""
    line = json.dumps(alert.to_dict(), sort_keys=True, default=str)
    errors: list[str] = []
    path: Path | None = config.path()
    try:
        append_line(config.path(), line)
    except OSError as exc:
        errors.append(f"alerts file {config.path()}: {exc}")
        path = None
    status = None
    if config.webhook_url:
        status, problem = post_json(config.webhook_url, line.encode(), config.webhook_timeout_s)
        if problem:
            errors.append(f"alerts webhook {_safe_url(config.webhook_url)}: {problem}")
    for error in errors:
        log.warning("alert %s of flow run %s not delivered: %s", alert.kind, alert.flow_run_id, error)
    return Delivery(path, status, tuple(errors))


def append_line(path: Path, line: str) -> None:
    """Append ``line`` and a newline to ``path`` in one ``write`` on an ``O_APPEND`` descriptor, so lines
    of alerts written at once by several processes never interleave; the folder is created."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, (line.rstrip("\n") + "\n").encode())
        os.fsync(fd)
    finally:
        os.close(fd)


def post_json(url: str, body: bytes, timeout_s: float) -> tuple[int | None, str | None]:
    """POST ``body`` (JSON) to ``url``: ``(status, None)`` on a 2xx answer, else ``(status or None, why)``."""
    request = urllib.request.Request(url, data=body, method="POST", headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=timeout_s) as response:  # noqa: S310 - scheme checked by AlertConfig
            status = int(response.status)
    except urllib.error.HTTPError as exc:
        return exc.code, f"HTTP {exc.code} {exc.reason}"
    except (urllib.error.URLError, OSError, ValueError) as exc:
        return None, f"{type(exc).__name__}: {getattr(exc, 'reason', exc)}"
    return status, None if 200 <= status < 300 else f"HTTP {status}"


def _safe_url(url: str) -> str:
    """``url`` without user, password, path and query (a webhook URL often holds a token)."""
    parts = urllib.parse.urlsplit(url)
    host = parts.hostname or "?"
    return f"{parts.scheme}://{host}{':' + str(parts.port) if parts.port else ''}/..."


def read_alerts(path: Path | str) -> list[dict[str, Any]]:
    """Every alert in an alerts file, oldest first ([] when there is none yet)."""
    file = Path(path)
    if not file.is_file():
        return []
    return [json.loads(line) for line in file.read_text().splitlines() if line.strip()]

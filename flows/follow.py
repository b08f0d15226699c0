"""Follow a flow run from the Prefect API: ``python -m flows.follow FLOW_RUN_ID [--timeout S]``.

What ``make demo`` shows while the monthly retrain runs on the worker. Until the run (and so every
sub-flow) is final, it prints one compact line (local time, where, what) for

- each state change of the run, its sub-flow runs (``[ingest-month]``, ``[build-dataset]``,
  ``[train-forecaster]``, ``[evaluate-and-register]``: flows in brackets) and their task runs
  (``train-cde  Running``, ``train-cde  Completed in 42 s``);
- each log line worth reading, from the run and its sub-flows: the library's (``pincode.*``: the
  stages' progress lines with ETA, ``pincode.core.progress``), the flows' own INFO lines (a stage's
  summary: ``gate: promote (...)``), and every WARNING or worse (first and last line);

and nothing else: not Prefect's bookkeeping ("Created task run", "Finished in state", the worker's
process lines) and no heartbeats. The same log lines are the run's logs in the Prefect UI.

On a run that is already final it prints what the API holds and stops, so it also reads a finished
run after the fact. Exit status: 0 when the run ended ``Completed``, 1 when it ended in another
state (or does not exist), 3 when ``--timeout`` passed first (the run itself goes on); 2 is a
usage error.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import logging
import re
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable
from typing import Any
from uuid import UUID

RUN_LOGGERS = ("prefect.flow_runs", "prefect.task_runs")
"""The loggers of ``get_run_logger()`` in a flow and in a task: the flows' own lines, and Prefect's."""

BOOKKEEPING = re.compile(
    r"^(Beginning (flow|subflow) run|Created (task|subflow) run|Executing |Submitting |Finished in state|"
    r"Opening process|Downloading flow code|Running \d+ deployment pull step|Running set_working_directory|"
    r"Process .* exited|Completed submission|Worker .* submitting|View at |Received flow run|Running on |"
    r"Deployment step .* completed|All deployment steps completed)"
)
"""Prefect's own INFO lines on the run loggers; the follower prints the state changes itself."""

QUIET_STATES = ("Pending", "Scheduled")
"""States not worth a line (a run waiting for the worker shows ``Late`` or ``AwaitingConcurrencySlot``)."""

WIDTH = 24
"""Width of the 'where' column: a task run's name, or a flow run's in brackets (``[train-forecaster]``)."""

MAX_CHARS = 240
"""A longer message (a stage's whole summary dict) is cut there; the Prefect UI has it whole."""

LAG_S = 4.0
"""Lines are held this long before printing, so that log lines (sent to the API in batches, every
2 s by default) and state changes print in time order."""


def keep(name: str, level: int, message: str) -> bool:
    """Whether a log record of logger ``name`` at ``level`` is printed (see the module docstring)."""
    if level >= logging.WARNING:
        return True
    if level < logging.INFO or "heartbeat" in message.lower():
        return False
    if name == "pincode" or name.startswith("pincode."):
        return True
    return name in RUN_LOGGERS and not BOOKKEEPING.match(message.lstrip())


def clock(when: dt.datetime) -> str:
    """``HH:MM:SS`` of ``when`` in local time."""
    return when.astimezone().strftime("%H:%M:%S")


def log_line(log: Any, where: str) -> str | None:
    """The printed line of ``log`` (a Prefect ``Log``: name, level, message, timestamp), or None
    when :func:`keep` drops it. A multi-line message shows its first line (and, from WARNING on,
    its last: the exception of a traceback) and how many lines it had."""
    if not keep(log.name, log.level, log.message):
        return None
    lines = [line.rstrip() for line in log.message.strip().splitlines() if line.strip()] or [""]
    text = lines[0]
    if len(lines) > 1:
        text += f" ... {lines[-1].strip()}" if log.level >= logging.WARNING else ""
        text += f" ({len(lines)} lines)"
    level = f"{logging.getLevelName(log.level)} " if log.level >= logging.WARNING else ""
    text = text if len(text) <= MAX_CHARS else text[: MAX_CHARS - 3] + "..."
    return f"{clock(log.timestamp)}  {where:<{WIDTH}} {level}{text}"


def state_lines(run: Any, label: str, announced: dict[UUID, str]) -> list[tuple[dt.datetime, str]]:
    """New ``(time, line)`` state changes of ``run`` (a Prefect ``FlowRun`` or ``TaskRun``) since the
    state recorded in ``announced`` (updated). A run seen for the first time after it started gets
    its ``Running`` line from its start time, so a finished run reads as it happened."""
    state = run.state
    if state is None:
        return []
    out: list[tuple[dt.datetime, str]] = []
    last = announced.get(run.id)
    if last is None and run.start_time is not None:
        out.append((run.start_time, f"{clock(run.start_time)}  {label:<{WIDTH}} Running"))
        last = "Running"
    if state.name != last and state.name not in QUIET_STATES:
        text = state.name
        if state.is_final() and run.start_time is not None:
            text += f" in {_seconds(run):.0f} s"
        if state.is_final() and not state.is_completed() and state.message:
            text += f": {state.message.strip().splitlines()[0][:300]}"
        out.append((state.timestamp, f"{clock(state.timestamp)}  {label:<{WIDTH}} {text}"))
        last = state.name
    if last is not None:
        announced[run.id] = last
    return out


def _seconds(run: Any) -> float:
    total = run.total_run_time.total_seconds() if run.total_run_time else 0.0
    if total <= 0 and run.start_time is not None and run.end_time is not None:
        total = (run.end_time - run.start_time).total_seconds()
    return total


def task_labels(runs: Iterable[Any], labels: dict[UUID, str]) -> None:
    """Label each task run not in ``labels`` yet: its name without Prefect's dynamic-key suffix
    (``train-cde-d07`` -> ``train-cde``) when it is the only run of that name in its flow run, else
    Prefect's name (mapped ``check-day-5f0``, ``check-day-309``); a name given with ``task_run_name``
    (``train-curriculum-40``) as is. A label once given is kept."""
    runs = list(runs)

    def base(run: Any) -> str:
        suffix = f"-{(run.dynamic_key or '')[:3]}"
        return run.name[: -len(suffix)] if len(suffix) > 1 and run.name.endswith(suffix) else run.name

    count = Counter((run.flow_run_id, base(run)) for run in runs)
    for run in runs:
        if run.id not in labels:
            labels[run.id] = base(run) if count[(run.flow_run_id, base(run))] == 1 else run.name


class Follower:
    """Polls the API for one flow run and its sub-flows; :meth:`poll` returns the new lines, timed.

    ``client``: a synchronous Prefect client (``get_client(sync_client=True)``).
    """

    def __init__(self, client: Any, flow_run_id: str | UUID) -> None:
        self.client = client
        self.root_id = UUID(str(flow_run_id))
        self.flow_runs: dict[UUID, Any] = {}
        self.labels: dict[UUID, str] = {}
        self._flow_names: dict[UUID, str] = {}
        self._announced: dict[UUID, str] = {}
        self._logs_seen: set[UUID] = set()
        self._since: dt.datetime | None = None

    @property
    def root(self) -> Any:
        return self.flow_runs[self.root_id]

    def poll(self) -> list[tuple[dt.datetime, str]]:
        """Read the run tree, its task runs and its new logs; the new ``(time, line)``s in time order."""
        from prefect.client.schemas.filters import (
            FlowRunFilter,
            FlowRunFilterParentFlowRunId,
            TaskRunFilter,
            TaskRunFilterFlowRunId,
            TaskRunFilterSubFlowRuns,
        )

        self.flow_runs[self.root_id] = self.client.read_flow_run(self.root_id)
        while True:  # sub-flows, and theirs
            found = self.client.read_flow_runs(
                flow_run_filter=FlowRunFilter(
                    parent_flow_run_id=FlowRunFilterParentFlowRunId(any_=list(self.flow_runs))
                )
            )
            new = [r for r in found if r.id not in self.flow_runs]
            self.flow_runs.update((r.id, r) for r in found)
            if not new:
                break
        for run in self.flow_runs.values():
            self.labels[run.id] = f"[{self._flow_name(run.flow_id)}]"
        tasks = list(
            _pages(
                lambda offset: self.client.read_task_runs(
                    task_run_filter=TaskRunFilter(
                        flow_run_id=TaskRunFilterFlowRunId(any_=list(self.flow_runs)),
                        subflow_runs=TaskRunFilterSubFlowRuns(exists_=False),
                    ),
                    offset=offset,
                    limit=200,
                )
            )
        )
        task_labels(tasks, self.labels)
        events = [
            e
            for run in self.flow_runs.values()
            if run.id != self.root_id
            for e in state_lines(run, self.labels[run.id], self._announced)
        ]
        events += [e for run in tasks for e in state_lines(run, self.labels[run.id], self._announced)]
        events += self._new_logs()
        events += state_lines(self.root, self.labels[self.root_id], self._announced)
        return sorted(events, key=lambda e: e[0])

    def _new_logs(self) -> list[tuple[dt.datetime, str]]:
        from prefect.client.schemas.filters import LogFilter, LogFilterFlowRunId, LogFilterLevel, LogFilterTimestamp
        from prefect.client.schemas.sorting import LogSort

        # logs reach the API in batches, so a late one may be older than the newest seen: re-read a margin
        after = LogFilterTimestamp(after_=self._since - dt.timedelta(seconds=60)) if self._since else None  # type: ignore[arg-type]  # pydantic coerces datetime
        flt = LogFilter(
            flow_run_id=LogFilterFlowRunId(any_=list(self.flow_runs)),
            level=LogFilterLevel(ge_=logging.INFO),
            timestamp=after,
        )
        out = []
        for log in _pages(
            lambda offset: self.client.read_logs(log_filter=flt, offset=offset, limit=200, sort=LogSort.TIMESTAMP_ASC)
        ):
            if log.id in self._logs_seen:
                continue
            self._logs_seen.add(log.id)
            self._since = max(self._since or log.timestamp, log.timestamp)
            where = self.labels.get(log.task_run_id) or self.labels.get(log.flow_run_id) or "?"
            line = log_line(log, where)
            if line is not None:
                out.append((log.timestamp, line))
        return out

    def _flow_name(self, flow_id: UUID) -> str:
        if flow_id not in self._flow_names:
            self._flow_names[flow_id] = self.client.read_flow(flow_id).name
        return self._flow_names[flow_id]


def _pages(read: Callable[[int], list[Any]], size: int = 200) -> Iterable[Any]:
    offset = 0
    while True:
        page = read(offset)
        yield from page
        if len(page) < size:
            return
        offset += size


def follow(
    flow_run_id: str,
    timeout_s: float = 3600.0,
    interval_s: float = 2.0,
    settle_s: float = 3.0,
    out: Callable[[str], None] = print,
    client: Any = None,
) -> int:
    """Print the lines of run ``flow_run_id`` (module docstring) until it is final or ``timeout_s``
    passes; the exit status (0 Completed, 1 another final state or no such run, 3 timeout).

    ``settle_s``: once the run is final, wait this long and read once more (the last log lines
    reach the API after the run's final state). ``client``: a synchronous Prefect client (default:
    ``get_client(sync_client=True)`` on ``PREFECT_API_URL``).
    """
    import httpx
    from prefect.client.orchestration import get_client
    from prefect.exceptions import ObjectNotFound

    deadline = time.monotonic() + timeout_s
    held: list[tuple[dt.datetime, str]] = []
    unreachable = False

    def emit(until: dt.datetime | None) -> None:
        held.sort(key=lambda e: e[0])
        while held and (until is None or held[0][0] <= until):
            out(held.pop(0)[1])

    with contextlib.nullcontext(client) if client is not None else get_client(sync_client=True) as client:
        follower = Follower(client, flow_run_id)
        while True:
            try:
                held.extend(follower.poll())
            except ObjectNotFound:
                out(f"no flow run {flow_run_id} on {client.api_url}")
                return 1
            except httpx.TransportError as exc:  # the server restarting, say: try again at the next poll
                if not unreachable:
                    out(f"(the Prefect API at {client.api_url} does not answer: {exc}; still trying)")
                unreachable = True
            else:
                unreachable = False
                state = follower.root.state
                if state is not None and state.is_final():
                    time.sleep(settle_s)
                    with contextlib.suppress(httpx.TransportError):
                        held.extend(follower.poll())
                    emit(None)
                    return 0 if state.is_completed() else 1
                emit(dt.datetime.now(dt.timezone.utc) - dt.timedelta(seconds=LAG_S))
            if time.monotonic() > deadline:
                emit(None)
                state = follower.root.state if follower.root_id in follower.flow_runs else None
                out(
                    f"still {state.name if state else 'unknown'} after {timeout_s:.0f} s; stopped following "
                    f"(the run goes on: prefect flow-run inspect {flow_run_id})"
                )
                return 3
            time.sleep(interval_s)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m flows.follow", description=__doc__.split("\n\n")[0])
    parser.add_argument("flow_run_id", help="the flow run to follow (printed by `prefect deployment run`)")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds to follow before giving up (3600)")
    parser.add_argument("--interval", type=float, default=2.0, help="seconds between two polls of the API (2)")
    args = parser.parse_args(argv)
    try:
        UUID(args.flow_run_id)
    except ValueError:
        parser.error(f"flow_run_id: expected a UUID, got {args.flow_run_id!r}")
    return follow(args.flow_run_id, args.timeout, args.interval, out=lambda line: print(line, flush=True))


if __name__ == "__main__":
    sys.exit(main())

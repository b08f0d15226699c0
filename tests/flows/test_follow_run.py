"""The demo's progress follower (``flows.follow``): which lines it prints, and a tiny retrain followed live.

Fast: the filter and the line format on synthetic Prefect logs and runs, and the progress line's
logging path (``pincode.core.progress``), which is how a stage's ETA reaches the flow run's logs.
Slow: ``prefect deployment run 'monthly-retrain/monthly-demo'`` of tiny data on the session's
worker (as ``make demo`` runs it), followed while it runs and once more after it finished: at
least one line per stage, the stages' progress lines with their ETA, never a heartbeat.
"""

from __future__ import annotations

import datetime as dt
import io
import logging
import re
import subprocess
import sys
import uuid

import pytest
from prefect.client.schemas.objects import Log, State, StateType, TaskRun

from flows.follow import MAX_CHARS, WIDTH, follow, keep, log_line, state_lines, task_labels
from pincode.core.progress import Progress
from tests.flows.conftest import ROOT
from tests.flows.tiny import MONTH, write_profile, write_source

T0 = dt.datetime(2026, 1, 5, 8, 0, 0, tzinfo=dt.timezone.utc)


def _log(name: str, message: str, level: int = logging.INFO, seconds: float = 0.0) -> Log:
    return Log(
        name=name, level=level, message=message, timestamp=T0 + dt.timedelta(seconds=seconds), flow_run_id=uuid.uuid4()
    )


def _clock(seconds: float) -> str:
    return (T0 + dt.timedelta(seconds=seconds)).astimezone().strftime("%H:%M:%S")


def test_keeps_library_and_stage_lines_and_drops_prefect_bookkeeping():
    kept = [
        ("pincode.core.progress", "train cde_60: 40/100 steps (2.1/s, 19.0s) ETA 28.6s loss=0.41"),
        ("pincode.lake", "published 2026-01-05: 7200 rows, 2 robots"),
        ("prefect.flow_runs", "autoencoder: {'recon_m': 0.12}"),
        ("prefect.task_runs", "gate: reject (challenger 0.91 m is not below unicycle)"),
    ]
    dropped = [
        ("prefect.flow_runs", "Beginning flow run 'clever-fox' for flow 'monthly-retrain'"),
        ("prefect.flow_runs", "Created task run 'ingest-0' for task 'ingest'"),
        ("prefect.task_runs", "Finished in state Completed()"),
        ("prefect.flow_runs", "Finished in state Completed('All states completed.')"),
        ("prefect.flow_runs.worker", "Opening process..."),
        ("prefect.flow_runs", "Running 1 deployment pull step(s)"),
        ("prefect.flow_runs", "Deployment step 'set_working_directory' completed successfully"),
        ("prefect.flow_runs", "All deployment steps completed successfully"),
        ("httpx", 'HTTP Request: POST http://127.0.0.1:4200/api/logs/ "HTTP/1.1 201 Created"'),
        ("prefect.flow_runs", "heartbeat: flow run still Running"),
    ]
    for name, message in kept:
        assert keep(name, logging.INFO, message), (name, message)
    for name, message in dropped:
        assert not keep(name, logging.INFO, message), (name, message)
    assert not keep("pincode.core.progress", logging.DEBUG, "train ae: 1/2 steps")
    # a warning or an error is always shown, whoever logs it
    assert keep("prefect.task_runs", logging.ERROR, "Finished in state Failed('Task run encountered an exception')")
    assert keep("mlflow", logging.WARNING, "model signature missing")


def test_line_is_time_where_and_first_line_and_a_traceback_shows_its_exception():
    line = log_line(
        _log("pincode.core.progress", "train ae: 1/2 steps (3.1/s, 0.3s) ETA 0.3s", seconds=5), "train-autoencoder"
    )
    assert line == f"{_clock(5)}  {'train-autoencoder':<{WIDTH}} train ae: 1/2 steps (3.1/s, 0.3s) ETA 0.3s"
    report = log_line(
        _log("prefect.flow_runs", "# Monthly retrain 2026-01\n\nDataset `abc`\n| model |"), "monthly-retrain"
    )
    assert report.endswith("# Monthly retrain 2026-01 (3 lines)")
    error = log_line(
        _log(
            "prefect.task_runs",
            "Task run failed with exception:\nTraceback (most recent call last):\n"
            '  File "x.py", line 1\nDataError: horizon 90 s is longer than the 60 s windows',
            level=logging.ERROR,
        ),
        "train-cde",
    )
    assert "ERROR Task run failed with exception: ... DataError: horizon 90 s" in error and error.endswith("(4 lines)")
    assert log_line(_log("prefect.task_runs", "Finished in state Completed()"), "ingest") is None
    summary = log_line(
        _log("prefect.flow_runs", "ingest (Completed): {" + "'rows_in': 2160, " * 50 + "}"), "ingest-month"
    )
    assert summary.endswith("...") and len(summary.split("ingest-month", 1)[1].strip()) == MAX_CHARS


def _task_run(
    name: str, state: State, start_s: float | None, end_s: float | None = None, dynamic_key: str = "0"
) -> TaskRun:
    at = lambda s: None if s is None else T0 + dt.timedelta(seconds=s)
    total = dt.timedelta(seconds=(end_s - start_s)) if start_s is not None and end_s is not None else dt.timedelta(0)
    return TaskRun(
        name=name,
        task_key="k",
        dynamic_key=dynamic_key,
        state=state,
        start_time=at(start_s),
        end_time=at(end_s),
        total_run_time=total,
    )


def test_state_changes_are_printed_once_each_with_the_run_time_at_the_end():
    announced: dict = {}
    pending = _task_run("train-cde-0", State(type=StateType.PENDING, name="Pending", timestamp=T0), None)
    assert state_lines(pending, "train-cde", announced) == []  # waiting is not news
    running = pending.model_copy(
        update={
            "state": State(type=StateType.RUNNING, name="Running", timestamp=T0 + dt.timedelta(seconds=1)),
            "start_time": T0 + dt.timedelta(seconds=1),
        }
    )
    assert [line for _, line in state_lines(running, "train-cde", announced)] == [
        f"{_clock(1)}  {'train-cde':<{WIDTH}} Running"
    ]
    assert state_lines(running, "train-cde", announced) == []  # polled again: nothing new
    done = running.model_copy(
        update={
            "state": State(type=StateType.COMPLETED, name="Completed", timestamp=T0 + dt.timedelta(seconds=43)),
            "end_time": T0 + dt.timedelta(seconds=43),
            "total_run_time": dt.timedelta(seconds=42),
        }
    )
    assert [line for _, line in state_lines(done, "train-cde", announced)] == [
        f"{_clock(43)}  {'train-cde':<{WIDTH}} Completed in 42 s"
    ]


def test_a_finished_run_read_after_the_fact_shows_its_start_and_its_end():
    failed = _task_run(
        "gate-0",
        State(
            type=StateType.FAILED,
            name="Failed",
            message="ValueError: no evaluation\nmore",
            timestamp=T0 + dt.timedelta(seconds=9),
        ),
        start_s=7,
        end_s=9,
    )
    assert [line for _, line in state_lines(failed, "gate", {})] == [
        f"{_clock(7)}  {'gate':<{WIDTH}} Running",
        f"{_clock(9)}  {'gate':<{WIDTH}} Failed in 2 s: ValueError: no evaluation",
    ]
    cached = _task_run("ingest-0", State(type=StateType.COMPLETED, name="Cached", timestamp=T0), None)
    assert [line for _, line in state_lines(cached, "ingest", {})] == [f"{_clock(0)}  {'ingest':<{WIDTH}} Cached"]


def test_task_labels_drop_the_dynamic_key_of_a_task_run_alone_in_its_flow_run():
    pending = State(type=StateType.PENDING, name="Pending")
    flow_run = uuid.uuid4()
    runs = [
        _task_run("train-cde-d07", pending, None, dynamic_key="d07a11"),
        _task_run("train-curriculum-40", pending, None, dynamic_key="9b1c"),
        _task_run("check-day-5f0", pending, None, dynamic_key="5f0e"),
        _task_run("check-day-309", pending, None, dynamic_key="3091"),
    ]
    runs = [r.model_copy(update={"flow_run_id": flow_run}) for r in runs]
    labels: dict = {}
    task_labels(runs, labels)
    assert [labels[r.id] for r in runs] == ["train-cde", "train-curriculum-40", "check-day-5f0", "check-day-309"]


def test_progress_logs_at_info_where_a_pincode_handler_listens_and_prints_otherwise():
    """Off a TTY, with a handler on ``pincode`` (Prefect's, in a flow run): INFO records of
    ``pincode.core.progress``, rate-limited (here: the first, then each new tenth of the total), the final
    line from close(); with none (a CLI into a pipe): lines on the stream as before."""
    records: list[logging.LogRecord] = []
    handler = logging.Handler()
    handler.emit = records.append
    lib = logging.getLogger("pincode")
    before = lib.level
    stream = io.StringIO()
    lib.setLevel(logging.INFO)
    lib.addHandler(handler)
    try:
        bar = Progress("train ae", total=100, unit="steps", interval_s=3600.0, stream=stream)
        for _ in range(100):
            bar.update(1, "loss=0.5")
        bar.close("loss=0.4")
    finally:
        lib.removeHandler(handler)
        lib.setLevel(before)
    lines = [r.getMessage() for r in records]
    assert stream.getvalue() == ""
    assert all(r.name == "pincode.core.progress" and r.levelno == logging.INFO for r in records)
    assert len(lines) == 11  # 1 step, 10 .. 90 steps, close()
    assert lines[0].startswith("train ae: 1/100 steps") and " ETA " in lines[0]
    assert lines[1].startswith("train ae: 10/100 steps") and lines[-2].startswith("train ae: 90/100 steps")
    assert lines[-1].startswith("train ae: 100/100 steps") and lines[-1].endswith("loss=0.4")

    records.clear()
    bar = Progress("train ae", total=2, unit="steps", interval_s=0.0, stream=stream)
    bar.update(1)
    bar.close()
    assert records == [] and stream.getvalue().count("train ae: ") == 2


class FakeAPI:
    """The five reads of the follower over fixed runs and logs (filters applied as the server does)."""

    api_url = "http://127.0.0.1:1/api"

    def __init__(self, root, subflows, parents, tasks, logs, flow_names):
        self.root, self.subflows, self.parents, self.tasks, self.logs = root, subflows, parents, tasks, logs
        self.flow_names = flow_names

    def read_flow_run(self, run_id):
        from prefect.exceptions import ObjectNotFound

        if run_id != self.root.id:
            raise ObjectNotFound(KeyError(run_id))
        return self.root

    def read_flow_runs(self, flow_run_filter):
        wanted = set(flow_run_filter.parent_flow_run_id.any_)
        return [r for r in self.subflows if self.parents[r.id] in wanted]

    def read_task_runs(self, task_run_filter, offset, limit):
        wanted = set(task_run_filter.flow_run_id.any_)
        return [r for r in self.tasks if r.flow_run_id in wanted][offset : offset + limit]

    def read_logs(self, log_filter, offset, limit, sort):
        wanted = set(log_filter.flow_run_id.any_)
        after = log_filter.timestamp.after_ if log_filter.timestamp else None
        logs = sorted(
            (
                g
                for g in self.logs
                if g.flow_run_id in wanted
                and g.level >= log_filter.level.ge_
                and (after is None or g.timestamp >= after)
            ),
            key=lambda g: g.timestamp,
        )
        return logs[offset : offset + limit]

    def read_flow(self, flow_id):
        return type("Flow", (), {"name": self.flow_names[flow_id]})()


def _flow_run(flow_id, state, start_s, end_s):
    from prefect.client.schemas.objects import FlowRun

    return FlowRun(
        flow_id=flow_id,
        state=state,
        start_time=T0 + dt.timedelta(seconds=start_s),
        end_time=T0 + dt.timedelta(seconds=end_s),
        total_run_time=dt.timedelta(seconds=end_s - start_s),
    )


def test_follow_prints_a_failed_run_in_time_order_and_exits_1():
    failed = lambda s, msg: State(
        type=StateType.FAILED, name="Failed", message=msg, timestamp=T0 + dt.timedelta(seconds=s)
    )
    root_flow, train_flow = uuid.uuid4(), uuid.uuid4()
    root = _flow_run(root_flow, failed(30, "1/2 states failed."), 0, 30)
    train = _flow_run(train_flow, failed(29, "train-cde failed"), 10, 29)
    cde = _task_run(
        "train-cde-d07",
        failed(28, "DataError: horizon 90 s is longer than the 60 s windows"),
        12,
        28,
        dynamic_key="d07e",
    ).model_copy(update={"flow_run_id": train.id})
    logs = [
        Log(
            name="pincode.core.progress",
            level=logging.INFO,
            message="train cde_90: 3/10 steps (1/s, 3.0s) ETA 7.0s",
            timestamp=T0 + dt.timedelta(seconds=15),
            flow_run_id=train.id,
            task_run_id=cde.id,
        ),
        Log(
            name="prefect.task_runs",
            level=logging.INFO,
            message="Finished in state Failed()",
            timestamp=T0 + dt.timedelta(seconds=28),
            flow_run_id=train.id,
            task_run_id=cde.id,
        ),
        Log(
            name="prefect.task_runs",
            level=logging.ERROR,
            message="Task run failed with exception:\nTraceback\n"
            "DataError: horizon 90 s is longer than the 60 s windows",
            timestamp=T0 + dt.timedelta(seconds=27.5),
            flow_run_id=train.id,
            task_run_id=cde.id,
        ),
    ]
    api = FakeAPI(
        root, [train], {train.id: root.id}, [cde], logs, {root_flow: "monthly-retrain", train_flow: "train-forecaster"}
    )
    printed: list[str] = []
    assert follow(str(root.id), interval_s=0, settle_s=0, out=printed.append, client=api) == 1
    body = [line.split("  ", 1)[1] for line in printed]
    assert [" ".join(b.split()) for b in body] == [
        "[monthly-retrain] Running",
        "[train-forecaster] Running",
        "train-cde Running",
        "train-cde train cde_90: 3/10 steps (1/s, 3.0s) ETA 7.0s",
        "train-cde ERROR Task run failed with exception: ... DataError: "
        "horizon 90 s is longer than the 60 s windows (3 lines)",
        "train-cde Failed in 16 s: DataError: horizon 90 s is longer than the 60 s windows",
        "[train-forecaster] Failed in 19 s: train-cde failed",
        "[monthly-retrain] Failed in 30 s: 1/2 states failed.",
    ]

    printed.clear()
    assert follow(str(uuid.uuid4()), interval_s=0, settle_s=0, out=printed.append, client=api) == 1
    assert printed[0].startswith("no flow run ")


def test_follow_gives_up_at_the_timeout_with_status_3_and_the_run_goes_on():
    flow_id = uuid.uuid4()
    root = _flow_run(flow_id, State(type=StateType.RUNNING, name="Running", timestamp=T0), 0, 0).model_copy(
        update={"end_time": None}
    )
    printed: list[str] = []
    api = FakeAPI(root, [], {}, [], [], {flow_id: "monthly-retrain"})
    assert follow(str(root.id), timeout_s=0, interval_s=0, out=printed.append, client=api) == 3
    assert printed[0].endswith("Running") and printed[-1].startswith("still Running after 0 s; stopped following")


# --- the real thing: a tiny monthly retrain through the demo deployment, followed -------------------

STAGES = {  # stage -> a piece of a line the follower must print for it
    "ingest": " ingest ",
    "dataset": " [build-dataset] ",
    "train-autoencoder": " train-autoencoder ",
    "train-cde": " train-cde ",
    "curriculum": " train-curriculum-",
    "evaluate": " evaluate-challenger ",
    "gate": " gate ",
}
PROGRESS = ("ingest: ", "dataset build: ", "train ae: ", "train cde_20: ", "evaluate challenger: ")


def _prefect(services, *args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    env = {**services.env, "PREFECT_API_URL": services.api_url, "PREFECT_HOME": str(services.state / "prefect")}
    return subprocess.run(
        [str(ROOT / ".venv" / "bin" / "prefect"), "--no-prompt", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _follow(services, run_id: str, timeout_s: int = 900) -> subprocess.CompletedProcess:
    env = {**services.env, "PREFECT_API_URL": services.api_url, "PREFECT_HOME": str(services.state / "prefect")}
    return subprocess.run(
        [sys.executable, "-m", "flows.follow", run_id, "--timeout", str(timeout_s), "--interval", "1"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s + 120,
    )


@pytest.mark.slow
def test_follower_prints_every_stage_of_a_tiny_demo_retrain(deployed, tmp_path):
    services = deployed  # `prefect deploy --all` ran once for the session
    source = write_source(tmp_path / "source", robots=2, minutes=6)
    profile = write_profile(tmp_path / "tiny.toml", steps=2, ae_steps=2, model_name="pincode-forecaster-follow")
    started = _prefect(
        services,
        "deployment",
        "run",
        "monthly-retrain/monthly-demo",
        "-p",
        f"month={MONTH}",
        "-p",
        f"source={source}",
        "-p",
        f"profile={profile}",
        "-p",
        f"data_root={tmp_path / 'data'}",
    )
    assert started.returncode == 0, started.stdout + started.stderr
    run_id = re.search(r"UUID:\s*([0-9a-f-]{36})", started.stdout).group(1)

    live = _follow(services, run_id)
    print(live.stdout)
    assert live.returncode == 0, live.stdout + live.stderr
    lines = live.stdout.splitlines()
    for stage, piece in STAGES.items():
        assert any(piece in line for line in lines), f"no line for stage {stage} ({piece!r})"
    assert any(" train-cde " in line and line.rstrip().endswith(" s") and "Completed in" in line for line in lines)
    # the library's progress lines reached the run's logs, at INFO, with an ETA while a stage runs
    for label in PROGRESS:
        assert any(label in line for line in lines), f"no progress line {label!r}"
    assert any("train ae: 1/2 steps" in line and " ETA " in line for line in lines)
    assert any(" [monthly-retrain] " in line and "Completed in" in line for line in lines)
    assert not [line for line in lines if "heartbeat" in line.lower()]
    assert not [line for line in lines if "Finished in state" in line or "Created task run" in line]

    # after the fact: the same story from the API, then it stops at once since the run is final
    again = _follow(services, run_id, timeout_s=60)
    assert again.returncode == 0, again.stdout + again.stderr
    for stage, piece in STAGES.items():
        assert any(piece in line for line in again.stdout.splitlines()), f"after the fact: no line for {stage}"
    assert any("train ae: " in line for line in again.stdout.splitlines())


def test_bad_run_id_is_refused_before_any_request():
    out = subprocess.run(
        [sys.executable, "-m", "flows.follow", "not-a-uuid"], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2 and "expected a UUID" in out.stderr


def test_make_demo_follows_the_run_with_the_follower_not_watch():
    demo = (ROOT / "infra" / "demo.sh").read_text()
    assert '-m flows.follow "$FLOW_RUN_ID"' in demo and "--watch" not in demo
    assert demo.index("FLOW_RUN_ID=") < demo.index("-m flows.follow") and 'tee -a "$STATE/retrain.log"' in demo

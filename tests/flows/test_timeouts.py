"""``[timeouts]`` (``pincode.retrain.timeouts.TimeoutConfig``) and how the monthly retrain applies it.

Fast: validation, the profiles' values, the retrain's own limit (``run_limit``), and that a timed-out
task is not retried. The limits reaching a real run (a stage past ``train_stage_s`` fails the run) are
checked on the session's Prefect server in ``test_alerts.py``.
"""

from __future__ import annotations

import signal
import time

import pytest

from flows.caching import retry_transient
from flows.monthly_retrain import RetrainTimedOut, run_limit
from pincode.core.errors import ConfigError
from pincode.retrain.timeouts import TimeoutConfig
from pincode.settings import Settings


def test_profiles_give_the_demo_minutes_and_production_hours():
    demo, production, bench = (Settings.load(p).timeouts for p in ("demo", "production", "bench"))
    assert demo.retrain_s <= 3600 and demo.train_stage_s <= 900
    assert production.retrain_s >= 4 * 3600 and production.train_stage_s >= 2 * 3600
    assert bench == TimeoutConfig()  # no table: the generous defaults
    for cfg in (demo, production, bench):
        assert max(cfg.ingest_s, cfg.dataset_s, cfg.train_s, cfg.evaluate_s) <= cfg.retrain_s


@pytest.mark.parametrize(
    "table, match",
    [
        ("retrain_s = 0", r"\[timeouts\].*retrain_s must be a positive number of seconds, got 0"),
        ('ingest_s = "1h"', r"ingest_s must be a positive number of seconds, got '1h'"),
        ("train_s = true", r"train_s must be a positive number of seconds"),
        ("train_s = nan", r"train_s must be a positive number"),
        ("retrain_s = 100\nevaluate_s = 50\ningest_s = 200", r"ingest_s \(200 s\) exceeds .*retrain_s \(100 s\)"),
        ("train_s = 60\ntrain_stage_s = 120", r"train_stage_s \(120 s\) exceeds .*train_s \(60 s\).*raise train_s"),
        ("train_stage = 5", r"unknown key\(s\) train_stage"),
    ],
)
def test_a_bad_limit_fails_at_load_naming_the_key(tmp_path, table, match):
    path = tmp_path / "p.toml"
    path.write_text(f'extends = "demo"\n[timeouts]\n{table}\n')
    with pytest.raises(ConfigError, match=match):
        Settings.load(path)


def test_a_limit_may_be_a_fraction_of_a_second_and_the_rest_keep_their_defaults(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[timeouts]\ntrain_stage_s = 0.5\n")
    cfg = Settings.load(path).timeouts
    assert cfg.train_stage_s == 0.5 and cfg.retrain_s == TimeoutConfig().retrain_s


def test_the_retrain_limit_interrupts_a_blocking_call_and_names_the_setting():
    """In the flow run's main thread with no other SIGALRM handler (a worker's flow-run process) the
    limit is an alarm: it interrupts a blocking call, not only Python code between calls."""
    previous = signal.signal(signal.SIGALRM, signal.SIG_DFL)  # pytest-timeout's handler, put back below
    try:
        t0 = time.monotonic()
        with pytest.raises(RetrainTimedOut, match=r"retrain_s = 0.3 s of profile demo"):
            with run_limit(0.3, "demo"):
                time.sleep(5)
        assert time.monotonic() - t0 < 3
    finally:
        signal.signal(signal.SIGALRM, previous)


def test_under_another_alarm_handler_the_limit_still_stops_python_code():
    """With a SIGALRM handler already set (pytest-timeout here) Prefect's scope is a watcher thread: it
    stops the body at its next Python instruction (a training loop between steps)."""
    t0 = time.monotonic()
    with pytest.raises(RetrainTimedOut, match=r"retrain_s = 0.3 s"):
        with run_limit(0.3, "demo"):
            while time.monotonic() - t0 < 5:
                time.sleep(0.01)
    assert time.monotonic() - t0 < 3
    with run_limit(5, "demo"):
        pass  # a block that ends in time is untouched


def test_a_task_that_timed_out_is_not_retried_but_a_network_time_out_is():
    from prefect.states import Failed
    from prefect.task_engine import TaskRunTimeoutError

    assert not retry_transient(None, None, Failed(data=TaskRunTimeoutError("Scope timed out after 1 second(s).")))
    assert retry_transient(None, None, Failed(data=TimeoutError("read timed out")))

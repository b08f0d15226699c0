"""``pincode.core.faults``: the injection points themselves (rules, hit counting, actions, the trace)."""

from __future__ import annotations

import errno
import signal
import subprocess
import sys

import pytest

from pincode.core import faults


@pytest.fixture(autouse=True)
def fresh(monkeypatch):
    monkeypatch.delenv(faults.ENV, raising=False)
    monkeypatch.delenv(faults.TRACE_ENV, raising=False)
    faults.reset()
    yield
    faults.reset()


def test_unset_is_a_no_op_and_counts_nothing():
    """Pass: with neither variable set a point returns at once and records no hit."""
    for _ in range(1000):
        faults.fault_point("lake.publish.before_swap")
    assert faults._hits == {}


def test_rules_parse_and_bad_rules_name_the_rule():
    """Pass: NAME[@HIT]:ACTION parses; a malformed rule is an error quoting it."""
    assert faults.parse_rules("a.b@2:kill, c.*:enospc") == [("a.b", 2, "kill"), ("c.*", 1, "enospc")]
    for bad in ("a.b", "a.b:explode", "a.b@x:kill", "a.b@0:kill", ":kill"):
        with pytest.raises(faults.FaultSpecError, match="rule"):
            faults.parse_rules(bad)


def test_os_errors_fire_on_the_chosen_hit_only(monkeypatch):
    """Pass: ENOSPC fires on hit 3 of its point, not before, not on other points; EACCES by prefix."""
    monkeypatch.setenv(faults.ENV, "x.write@3:enospc,y.*:eacces")
    faults.fault_point("x.write")
    faults.fault_point("x.write")
    faults.fault_point("x.other")
    with pytest.raises(OSError) as info:
        faults.fault_point("x.write")
    assert info.value.errno == errno.ENOSPC and "x.write, hit 3" in str(info.value)
    faults.fault_point("x.write")  # hit 4: passes
    with pytest.raises(PermissionError) as info:
        faults.fault_point("y.anything")
    assert info.value.errno == errno.EACCES


def test_trace_records_every_hit_in_order(monkeypatch, tmp_path):
    """Pass: the trace file lists each hit as NAME HIT, in the order they happened."""
    trace = tmp_path / "trace.txt"
    monkeypatch.setenv(faults.TRACE_ENV, str(trace))
    for name in ("a", "b", "a"):
        faults.fault_point(name)
    assert trace.read_text().splitlines() == ["a 1", "b 1", "a 2"]


def test_kill_is_a_real_sigkill_that_skips_finally(tmp_path):
    """Pass: the child dies by SIGKILL at the point; its ``finally`` block never runs."""
    marker = tmp_path / "finally-ran"
    code = (
        "from pincode.core.faults import fault_point\n"
        f"try:\n    fault_point('p')\nfinally:\n    open({str(marker)!r}, 'w').close()\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], env={faults.ENV: "p:kill", "PATH": ""}, timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert not marker.exists()

"""Flow parameters that choose code are names from an allowlist: an injected command or address
fails before any work, with one line naming the parameter (issue 17)."""

import sys

import pytest

from flows.runners import check_task_runner, make_task_runner
from pincode.core.errors import ConfigError
from pincode.train.launch import check_launcher, launcher_argv
from tests.flows.tiny import MONTH, write_profile, write_source


@pytest.mark.parametrize(
    "value",
    [
        "bash -c 'touch /tmp/pwned'",
        "/usr/bin/python3",
        "torchrun --standalone --nproc_per_node 2",
        "torchrun-0",
        "torchrun-65",
        "torchrun-2 ; id",
        "subprocess " + "x",
    ],
)
def test_a_launcher_that_is_not_a_name_is_refused(value):
    with pytest.raises(ConfigError, match=r"^train_launcher "):
        launcher_argv(value)


def test_launcher_names_map_to_this_interpreter():
    assert launcher_argv("") == launcher_argv("local") == []
    assert launcher_argv("subprocess") == [sys.executable]
    assert launcher_argv("torchrun-2") == [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node",
        "2",
    ]
    assert check_launcher(" torchrun-8 ") == "torchrun-8"


@pytest.mark.parametrize(
    "value", ["tcp://attacker:8786", "tls://10.0.0.1:8786", "threads:-1", "threads:2x", "dask:0", "spark"]
)
def test_a_task_runner_that_is_not_a_name_is_refused(value):
    with pytest.raises(ConfigError, match=r"^task_runner "):
        check_task_runner(value)


def test_a_scheduler_address_comes_from_the_worker_environment(monkeypatch):
    monkeypatch.delenv("PINCODE_DASK_SCHEDULER", raising=False)
    with pytest.raises(ConfigError, match=r"PINCODE_DASK_SCHEDULER is not set"):
        make_task_runner("dask-cluster")
    monkeypatch.setenv("PINCODE_DASK_SCHEDULER", "tcp://127.0.0.1:1")
    runner = make_task_runner("dask-cluster")
    assert runner.address == "tcp://127.0.0.1:1"  # built, not connected: no scheduler needed here


@pytest.mark.slow
@pytest.mark.parametrize(
    "params", [{"train_launcher": "bash -c 'touch {probe}'"}, {"task_runner": "tcp://127.0.0.1:9"}]
)
def test_the_retrain_flow_refuses_before_any_work(on_services, tmp_path, params):
    from flows.monthly_retrain import monthly_retrain

    probe = tmp_path / "pwned"
    params = {k: v.format(probe=probe) for k, v in params.items()}
    source = write_source(tmp_path / "source", robots=2, minutes=6)
    data_root = tmp_path / "data"
    with pytest.raises(ConfigError, match=f"^{next(iter(params))} "):
        monthly_retrain(
            month=MONTH,
            source=str(source),
            profile=str(write_profile(tmp_path / "tiny.toml")),
            data_root=str(data_root),
            **params,
        )
    assert not data_root.exists(), "the flow did work before checking its parameters"
    assert not probe.exists()

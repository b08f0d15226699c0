"""The ingest sub-flow on a local 2-worker Dask cluster writes the same lake as the default runner."""

import json

import pytest

from flows.caching import content_hash
from tests.flows.tiny import DAYS, MONTH, write_profile, write_source

pytestmark = pytest.mark.slow


def test_dask_runner_gives_the_same_lake_content_and_the_bench_times_both(on_services, tmp_path, capsys):
    """Through ``python -m flows.bench_runners``: both runners timed, their lakes byte-identical (the
    hash of a non-empty lake), each lake removed once hashed. (One flow process: a ``local`` flow run
    after a ``dask`` one in the same process crashed with a RecursionError inside Prefect, so the
    runners go in this order and no other test runs flows after it.)"""
    from flows.bench_runners import main

    source = write_source(tmp_path / "source", robots=2, minutes=6)
    profile = str(write_profile(tmp_path / "tiny.toml"))
    bench = tmp_path / "bench"
    args = [MONTH, str(source), str(bench), "--runners", "local,dask:2", "--profile", profile]
    assert main([*args, "--json", str(tmp_path / "b.json")]) == 0
    out = json.loads((tmp_path / "b.json").read_text())
    assert out["same_content_hash"] is True and set(out["runners"]) == {"local", "dask:2"}
    for figures in out["runners"].values():
        assert figures["days"] == len(DAYS) and figures["seconds"] > 0
        assert figures["content_hash"] != content_hash(tmp_path / "no-such-lake")  # not the empty lake's
    assert list(bench.iterdir()) == []  # removed once hashed (no --keep)
    said = capsys.readouterr()
    assert "same content hash: true" in said.out and "bench runners: dask:2: " in said.err


def test_the_runner_bench_refuses_a_bad_runner_before_writing(tmp_path):
    from flows.bench_runners import bench_runners
    from pincode.errors import ConfigError

    with pytest.raises(ConfigError, match="not an allowed name"):
        bench_runners(MONTH, tmp_path / "source", tmp_path / "bench", ("spark",), "demo")
    assert list((tmp_path / "bench").iterdir()) == []
    with pytest.raises(ValueError, match="name at least one task runner"):
        bench_runners(MONTH, tmp_path / "source", tmp_path / "bench", (), "demo")


def test_runner_spec_errors_are_config_errors():
    from flows.runners import make_task_runner
    from pincode.errors import ConfigError

    with pytest.raises(ConfigError, match="between 1 and 64"):
        make_task_runner("threads:0")
    with pytest.raises(ConfigError, match="not an allowed name"):
        make_task_runner("spark")
    assert type(make_task_runner("dask:3")).__name__ == "DaskTaskRunner"
    assert type(make_task_runner("dask-local")).__name__ == "DaskTaskRunner"

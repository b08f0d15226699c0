"""The ingest sub-flow on a local 2-worker Dask cluster writes the same lake as the default runner."""

import pytest

from flows.caching import content_hash, partition_files
from flows.ingest_month import run_with
from tests.flows.tiny import DAYS, MONTH, write_profile, write_source

pytestmark = pytest.mark.slow


def test_dask_runner_gives_the_same_lake_content(on_services, tmp_path):
    source = write_source(tmp_path / "source", robots=2, minutes=6)
    profile = str(write_profile(tmp_path / "tiny.toml"))
    local = run_with("local")(MONTH, str(source), str(tmp_path / "lake-local"), profile)
    dask = run_with("dask:2")(MONTH, str(source), str(tmp_path / "lake-dask"), profile)
    assert local["days"] == dask["days"] == list(DAYS)
    assert len(partition_files(tmp_path / "lake-dask", "poses_1hz")) == len(DAYS)
    assert content_hash(tmp_path / "lake-local") == content_hash(tmp_path / "lake-dask")


def test_runner_spec_errors_are_config_errors():
    from flows.runners import make_task_runner
    from pincode.errors import ConfigError

    with pytest.raises(ConfigError, match="between 1 and 64"):
        make_task_runner("threads:0")
    with pytest.raises(ConfigError, match="not an allowed name"):
        make_task_runner("spark")
    assert type(make_task_runner("dask:3")).__name__ == "DaskTaskRunner"
    assert type(make_task_runner("dask-local")).__name__ == "DaskTaskRunner"

"""The ingest sub-flow on a local 2-worker Dask cluster writes the same lake as the default runner."""

import json
import subprocess
import sys

import pytest

from flows.caching import content_hash
from tests.flows.conftest import ROOT
from tests.flows.tiny import DAYS, MONTH, write_profile, write_source

pytestmark = pytest.mark.slow


def test_dask_runner_gives_the_same_lake_content_and_the_bench_times_both(services, tmp_path):
    """Through ``python -m flows.bench_runners``: both runners timed, their lakes byte-identical (the
    hash of a non-empty lake), each lake removed once hashed. The command runs in a child process
    against the session's servers: a ``local`` flow run after a ``dask`` one in the same process
    crashed with a RecursionError inside Prefect, so no flow of this process may follow a Dask one,
    and the child keeps that state (and the Dask cluster) out of the test process."""
    source = write_source(tmp_path / "source", robots=2, minutes=6)
    profile = str(write_profile(tmp_path / "tiny.toml"))
    bench = tmp_path / "bench"
    args = [MONTH, str(source), str(bench), "--runners", "local,dask:2", "--profile", profile]
    env = {
        **services.env,
        "PREFECT_API_URL": services.api_url,
        "PREFECT_HOME": str(services.state / "prefect"),
        "PREFECT_RESULTS_LOCAL_STORAGE_PATH": str(tmp_path / "results"),
        "MLFLOW_TRACKING_URI": services.mlflow_uri,
    }
    done = subprocess.run(
        [sys.executable, "-m", "flows.bench_runners", *args, "--json", str(tmp_path / "b.json")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stdout + done.stderr[-4000:]
    out = json.loads((tmp_path / "b.json").read_text())
    assert out["same_content_hash"] is True and set(out["runners"]) == {"local", "dask:2"}
    for figures in out["runners"].values():
        assert figures["days"] == len(DAYS) and figures["seconds"] > 0
        assert figures["content_hash"] != content_hash(tmp_path / "no-such-lake")  # not the empty lake's
    assert list(bench.iterdir()) == []  # removed once hashed (no --keep)
    assert "same content hash: true" in done.stdout and "bench runners: dask:2: " in done.stderr


def test_the_runner_bench_refuses_a_bad_runner_before_writing(tmp_path):
    from flows.bench_runners import bench_runners
    from pincode.core.errors import ConfigError

    with pytest.raises(ConfigError, match="not an allowed name"):
        bench_runners(MONTH, tmp_path / "source", tmp_path / "bench", ("spark",), "demo")
    assert list((tmp_path / "bench").iterdir()) == []
    with pytest.raises(ValueError, match="name at least one task runner"):
        bench_runners(MONTH, tmp_path / "source", tmp_path / "bench", (), "demo")


def test_runner_spec_errors_are_config_errors():
    from flows.runners import make_task_runner
    from pincode.core.errors import ConfigError

    with pytest.raises(ConfigError, match="between 1 and 64"):
        make_task_runner("threads:0")
    with pytest.raises(ConfigError, match="not an allowed name"):
        make_task_runner("spark")
    assert type(make_task_runner("dask:3")).__name__ == "DaskTaskRunner"
    assert type(make_task_runner("dask-local")).__name__ == "DaskTaskRunner"

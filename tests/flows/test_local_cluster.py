"""The flows' local Dask cluster: its workers keep glibc's own malloc thresholds (no MALLOC_TRIM_THRESHOLD_)."""

import json
import os
import subprocess
import sys

CHILD = """
import json, os, sys
import distributed
from flows.runners import local_cluster

make = local_cluster if sys.argv[1] == "flows" else distributed.LocalCluster
with make(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
    with distributed.Client(cluster) as client:
        env = client.run(lambda: {k: os.environ.get(k) for k in ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS")})
print(json.dumps(list(env.values())[0]))
"""


def _worker_env(kind: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    done = subprocess.run(
        [sys.executable, "-c", CHILD, kind], capture_output=True, text=True, env=env, timeout=120, check=True
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_workers_keep_glibc_thresholds_and_the_other_pre_spawn_variables():
    """Pass: a plain LocalCluster's worker has distributed's MALLOC_TRIM_THRESHOLD_=65536 (1.7x slower
    resampling, flows.runners.local_cluster's docstring); the flows' cluster's worker has none, and
    the same OMP_NUM_THREADS as the plain one."""
    plain, flows = _worker_env("plain"), _worker_env("flows")
    assert plain["MALLOC_TRIM_THRESHOLD_"] == "65536"
    assert flows["MALLOC_TRIM_THRESHOLD_"] is None
    assert flows["OMP_NUM_THREADS"] == plain["OMP_NUM_THREADS"] is not None

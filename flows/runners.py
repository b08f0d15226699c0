"""The task-runner setting of the flows: the default local runner, or Dask (prefect-dask).

``"local"``            Prefect's thread-pool runner with its default size.
``"threads:N"``        a thread pool of N workers.
``"dask"``/``"dask:N"``  a temporary local ``distributed`` cluster of N worker processes (default 2).
``"tcp://host:8786"``  an existing ``distributed`` scheduler (workers on other machines).
"""

from __future__ import annotations

from typing import Any

from pincode.errors import ConfigError


def make_task_runner(spec: str = "local") -> Any:
    """A Prefect task runner for ``spec`` (see the module docstring); ConfigError for anything else."""
    spec = (spec or "local").strip()
    if spec == "local":
        from prefect.task_runners import ThreadPoolTaskRunner

        return ThreadPoolTaskRunner()
    if spec.startswith("threads:"):
        from prefect.task_runners import ThreadPoolTaskRunner

        return ThreadPoolTaskRunner(max_workers=_count(spec, "threads"))
    if spec == "dask" or spec.startswith("dask:") or spec.startswith("tcp://"):
        try:
            from prefect_dask import DaskTaskRunner
        except ImportError as exc:
            raise ConfigError(f"task_runner {spec!r} needs prefect-dask and distributed: pip install prefect-dask") from exc
        if spec.startswith("tcp://"):
            return DaskTaskRunner(address=spec)
        workers = 2 if spec == "dask" else _count(spec, "dask")
        return DaskTaskRunner(cluster_kwargs={"n_workers": workers, "threads_per_worker": 1, "processes": True, "dashboard_address": None})
    raise ConfigError(f"task_runner {spec!r}: use local, threads:N, dask, dask:N or tcp://HOST:PORT")


def _count(spec: str, kind: str) -> int:
    try:
        n = int(spec.split(":", 1)[1])
    except ValueError:
        n = 0
    if n < 1:
        raise ConfigError(f"task_runner {spec!r}: {kind}:N needs a positive worker count")
    return n

"""The two flow parameters that choose code: ``task_runner`` and ``train_launcher``, by name only.

Anyone who can create a flow run on the Prefect API sets these, so neither is ever a command line
or an address. Each is a name from a fixed allowlist; what a name runs is decided here, and the one
address involved (an existing Dask scheduler) comes from the worker's environment, set by whoever
started the worker. An unknown value fails before any work, with one line naming the parameter.

``task_runner`` (the per-day work of ``ingest-month``):

``local``                  Prefect's thread-pool runner with its default size.
``threads:N``              a thread pool of N workers (1..64).
``dask-local``, ``dask:N`` a temporary local ``distributed`` cluster of N worker processes (default 2;
                           ``dask`` is the same as ``dask-local``), started by :func:`local_cluster`.
``dask-cluster``           the existing ``distributed`` scheduler at ``$PINCODE_DASK_SCHEDULER``
                           (e.g. ``tcp://sched:8786``), set in the worker's environment.

``train_launcher`` (how each training stage runs: ``local``, ``subprocess``, ``torchrun-N``) is checked
and launched by the library, ``pincode.train.launch`` (no Prefect there); this module holds what is
Prefect's: the task runners.
"""

from __future__ import annotations

import os
import re
from typing import Any

from pincode.core.errors import ConfigError

SCHEDULER_ENV = "PINCODE_DASK_SCHEDULER"
MAX_WORKERS = 64
TASK_RUNNER_NAMES = "local, threads:N, dask-local, dask:N or dask-cluster (address from $" + SCHEDULER_ENV + ")"

_THREADS = re.compile(r"threads:(\d+)")
_DASK = re.compile(r"dask:(\d+)")


def _count(match: re.Match[str] | None, parameter: str, spec: str) -> int:
    n = int(match.group(1)) if match else 0
    if not 1 <= n <= MAX_WORKERS:
        raise ConfigError(f"{parameter} {spec!r}: the count must be between 1 and {MAX_WORKERS}")
    return n


def check_task_runner(spec: str) -> str:
    """``spec`` normalised (empty means ``local``) if it is an allowed task-runner name; ConfigError otherwise."""
    spec = (spec or "local").strip()
    if spec in ("local", "dask", "dask-local", "dask-cluster"):
        return spec
    if spec.startswith("threads:"):
        _count(_THREADS.fullmatch(spec), "task_runner", spec)
        return spec
    if spec.startswith("dask:"):
        _count(_DASK.fullmatch(spec), "task_runner", spec)
        return spec
    if "://" in spec:
        raise ConfigError(
            f"task_runner {spec!r}: a scheduler address is not a run parameter; set ${SCHEDULER_ENV} "
            f"on the worker and pass task_runner=dask-cluster"
        )
    raise ConfigError(f"task_runner {spec!r}: not an allowed name; use {TASK_RUNNER_NAMES}")


def make_task_runner(spec: str = "local") -> Any:
    """A Prefect task runner for the allowed name ``spec`` (module docstring); ConfigError for anything else."""
    spec = check_task_runner(spec)
    if spec == "local" or spec.startswith("threads:"):
        from prefect.task_runners import ThreadPoolTaskRunner

        if spec == "local":
            return ThreadPoolTaskRunner()
        return ThreadPoolTaskRunner(max_workers=_count(_THREADS.fullmatch(spec), "task_runner", spec))
    try:
        from prefect_dask import DaskTaskRunner
    except ImportError as exc:
        raise ConfigError(f"task_runner {spec!r} needs prefect-dask and distributed: pip install prefect-dask") from exc
    if spec == "dask-cluster":
        address = os.environ.get(SCHEDULER_ENV, "").strip()
        if not address:
            raise ConfigError(f"task_runner 'dask-cluster': ${SCHEDULER_ENV} is not set on this worker")
        return DaskTaskRunner(address=address)
    workers = 2 if spec in ("dask", "dask-local") else _count(_DASK.fullmatch(spec), "task_runner", spec)
    return DaskTaskRunner(
        cluster_class=local_cluster,
        cluster_kwargs={"n_workers": workers, "threads_per_worker": 1, "processes": True, "dashboard_address": None},
    )


def local_cluster(**kwargs: Any) -> Any:
    """A ``distributed.LocalCluster`` whose worker processes keep glibc's own malloc thresholds.

    distributed starts each worker with ``MALLOC_TRIM_THRESHOLD_=65536`` (its
    ``distributed.nanny.pre-spawn-environ``), which also freezes glibc's mmap threshold at 128 KiB:
    every large array the resampler frees goes back to the system and the next one faults its pages
    in again. Measured (AMD EPYC, AVX-512, 2026-12-24; 100 robots x 4 days, ``resample_lake``,
    ``workers = 1``): 41.6 s and 24 M minor page faults with that variable, 24.7 s and 2.2 M without
    it (the flow's resample-day took 11 s a day on the 2-worker cluster against the library's 6.4).
    The other pre-spawn variables (``OMP_NUM_THREADS`` and the like) are kept. A ``dask-cluster``
    scheduler started by someone else keeps its own configuration.
    """
    import dask
    import distributed

    environ = dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {}
    kept = {k: v for k, v in environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": kept}):
        return distributed.LocalCluster(**kwargs)

"""Flow ``monthly-retrain`` (deployment ``monthly``): last month's logs -> a gated new model.

ingest-month -> build-dataset -> data-health -> train-forecaster -> evaluate-and-register (sub-flows
but data-health, a task that fails the run before training when the month is too damaged), all
logging into one MLflow run of experiment ``pincode``. ``month`` defaults to the month before
the run's *scheduled* start (so a run scheduled for 03:00 on 1 December retrains on November,
even if it starts late). Paths are relative to the working directory (the checkout, set by
``prefect.yaml``'s pull step) unless given absolute.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import logging
from pathlib import Path
from typing import Any

from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE

from flows.alerts import on_run_crashed, on_run_failed
from flows.build_dataset import build_dataset_flow
from flows.caching import retry_transient
from flows.data_health import data_health
from flows.evaluate_register import evaluate_and_register
from flows.ingest_month import ingest_month
from flows.pinned import Profile, pin, settings_of
from flows.runners import make_task_runner
from flows.train_forecaster import train_forecaster
from pincode.core.months import month_days, previous_month


def default_month() -> str:
    """The month before this flow run's scheduled start (now, outside a scheduled run):
    ``pincode.core.months.previous_month``."""
    from prefect.runtime import flow_run

    scheduled = flow_run.scheduled_start_time
    when = scheduled if isinstance(scheduled, dt.datetime) else dt.datetime.now(dt.timezone.utc)
    return previous_month(when)


def whole_config(profile: Profile) -> dict[str, Any]:
    """Every config of the profile as nested plain data (logged whole with the run)."""

    return settings_of(profile).whole_config()


@contextlib.contextmanager
def library_logs(level: int = logging.INFO):
    """Let the library's records at ``level`` and above (the stages' progress and ETA lines of
    ``pincode.core.progress``) reach this run's logs while the block runs.

    Prefect attaches its API handler to the ``pincode`` logger (``PREFECT_LOGGING_EXTRA_LOGGERS``,
    set by ``infra/services.sh``) but leaves its level unset, so it inherits the root's WARNING and
    drops INFO. A level someone set is kept; the unset one is restored afterwards (a test process
    runs many flows).
    """
    lib = logging.getLogger("pincode")
    before = lib.level
    if before == logging.NOTSET:
        lib.setLevel(level)
    try:
        yield
    finally:
        lib.setLevel(before)


class RetrainTimedOut(TimeoutError):
    """The monthly retrain ran past its profile's ``[timeouts] retrain_s``."""


@contextlib.contextmanager
def run_limit(seconds: float, profile: str):
    """Fail the block with :class:`RetrainTimedOut` once it has run ``seconds``.

    The flow's own ``timeout_seconds`` is fixed when the deployment loads the flow, before the run's
    ``profile`` is known, so the retrain bounds its body with Prefect's ``timeout`` scope instead (an
    alarm in the run's main thread; the sub-flows' and tasks' limits nest inside it). The run then
    ends ``Failed`` (``TimedOut``) and its failure hook writes the alert.
    """
    from prefect.utilities.timeout import timeout

    try:
        with timeout(seconds=seconds, timeout_exc_type=RetrainTimedOut):
            yield
    except RetrainTimedOut as exc:
        raise RetrainTimedOut(
            f"monthly-retrain ran past [timeouts] retrain_s = {seconds:g} s of profile {profile}"
        ) from exc


@task(
    name="start-mlflow-run",
    cache_policy=NO_CACHE,
    retries=3,
    retry_delay_seconds=[2, 5, 15],
    retry_condition_fn=retry_transient,
)
def start_mlflow_run(month: str, profile: Profile, source: str) -> str:
    """Create the MLflow run of this retrain (whole config, git commit, Prefect flow-run id); its id."""
    from prefect.runtime import flow_run

    settings = settings_of(profile)
    config = {**settings.whole_config(), "month": month, "source": source}
    tracker = settings.tracker()
    return tracker.start_run(
        f"retrain-{month}", config, {"month": month, "prefect_flow_run_id": str(flow_run.id or "")}
    )


@task(
    name="end-mlflow-run",
    cache_policy=NO_CACHE,
    retries=3,
    retry_delay_seconds=[2, 5, 15],
    retry_condition_fn=retry_transient,
)
def end_mlflow_run(run_id: str, profile: Profile, ok: bool) -> None:

    settings_of(profile).tracker().end_run(run_id, ok)


@flow(name="monthly-retrain", log_prints=True, on_failure=[on_run_failed], on_crashed=[on_run_crashed])
def monthly_retrain(
    month: str | None = None,
    source: str = "data/source/poses",
    profile: str = "demo",
    data_root: str = "data",
    task_runner: str = "local",
    train_launcher: str = "local",
    baselines: str = "unicycle,constant_velocity",
) -> dict[str, Any]:
    """Retrain on ``month`` (``YYYY-MM``; default: the month before the scheduled start) of ``source``.

    ``profile`` names the configs (``demo``, ``bench``, ``paper`` or a TOML path), read once as the run
    starts: its sub-flows and tasks get that configuration (``flows.pinned``), so an edit of the file
    during the run reaches the next run only; ``data_root``
    holds ``lake/``, ``datasets/``, ``runs/`` and ``retrains/``; ``task_runner`` names the runner of
    the per-day work (``local``, ``threads:N``, ``dask-local``, ``dask:N``, ``dask-cluster``) and
    ``train_launcher`` how each training stage runs (``local``, ``subprocess``, ``torchrun-N``): names
    from the allowlists of ``flows.runners``, checked before any work (never a command or an address);
    ``baselines`` (``all`` or a comma list, as ``pincode evaluate --baselines``) names what the new
    model is evaluated beside: the analytic ones always, the learned ones (gru, lstm, tcn,
    transformer) trained in this run with PINCoDE's loss and schedule.
    Returns the gate decision (verdict, reason, version, champion) and the report path.
    """
    from flows.runners import check_task_runner
    from pincode.baselines.registry import LEARNED, parse_baselines
    from pincode.settings import DataPaths
    from pincode.train.launch import check_launcher

    task_runner, train_launcher = check_task_runner(task_runner), check_launcher(train_launcher)
    config = pin(profile)  # the one read of the profile: every sub-flow and task below gets this configuration
    limits = settings_of(config).timeouts
    paths = DataPaths(Path(data_root))
    logger = get_run_logger()
    learned = [name for name in parse_baselines(baselines) if name in LEARNED]
    month = month or default_month()
    days = month_days(month)
    lake = str(paths.lake)
    with library_logs(), run_limit(limits.retrain_s, profile):
        logger.info("monthly retrain of %s from %s (profile %s)", month, source, profile)
        ingest = ingest_month.with_options(task_runner=make_task_runner(task_runner), timeout_seconds=limits.ingest_s)
        ingested = ingest(month, source, lake, config)
        dataset = build_dataset_flow.with_options(timeout_seconds=limits.dataset_s)(
            lake, str(paths.datasets), config, start=days[0], end=days[-1]
        )
        run_id = start_mlflow_run(month, config, source)
        ok = False
        try:
            log_dataset(run_id, dataset, config)
            out_dir = str(paths.retrains / f"{month}-{run_id[:8]}")
            health = data_health(  # fails the run before training when the month is too damaged ([health])
                run_id, lake, dataset["path"], month, days[0], days[-1], out_dir, data_root, config
            )
            trained = train_forecaster.with_options(timeout_seconds=limits.train_s)(
                dataset["path"], dataset["id"], str(paths.runs), config, run_id, train_launcher, learned
            )
            selection = (trained.get("selection") or {}).get("reason")
            result = evaluate_and_register.with_options(timeout_seconds=limits.evaluate_s)(
                run_id,
                dataset["path"],
                dataset["id"],
                trained["model_dir"],
                out_dir,
                config,
                month,
                selection,
                trained.get("baselines"),
                health,
            )
            ok = True
        finally:
            end_mlflow_run(run_id, config, ok)
        print(result["markdown"])
        return {
            "month": month,
            "days": ingested["days"],
            "dataset": dataset["id"],
            "run_id": run_id,
            "selected_stage": trained.get("selected_stage"),
            "cached": {"ingest": ingested["ingest_cached"], "dataset": dataset["cached"]},
            **{k: result[k] for k in ("verdict", "reason", "version", "champion", "previous_champion", "report")},
        }


@task(
    name="log-dataset",
    cache_policy=NO_CACHE,
    retries=3,
    retry_delay_seconds=[2, 5, 15],
    retry_condition_fn=retry_transient,
)
def log_dataset(run_id: str, dataset: dict[str, Any], profile: Profile) -> None:
    """Log the built ``dataset`` (id, path, its ``manifest.json``) as an input of MLflow run ``run_id``."""
    import json

    manifest_path = Path(dataset["path"]) / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    settings_of(profile).tracker().log_dataset(run_id, dataset["id"], dataset["path"], manifest)


if __name__ == "__main__":  # pragma: no cover - `python flows/monthly_retrain.py 2026-01`
    import sys

    print(monthly_retrain(month=sys.argv[1] if len(sys.argv) > 1 else None))

"""Task ``data-health`` of the monthly retrain: the month's data health, recorded, then checked.

After the dataset build and before any training, ``pincode.data.health.month_health`` measures the
month (rows in / kept / quarantined by rule, gaps, robots, coverage, calibration drift against last
month); the document is written to the retrain folder as ``health.json`` (the next month finds its
dataset there), logged to the MLflow run as ``health.*`` metrics and the ``health`` artifact, and
shown as the table artifact ``data-health``. Then ``pincode.lake.health_config.check_health`` fails
the run, naming every broken ``[health]`` threshold, when the month is too damaged to train on.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from prefect import get_run_logger, task
from prefect.cache_policies import NO_CACHE

from flows.caching import retry_transient
from flows.pinned import Profile, settings_of


@task(
    name="data-health",
    cache_policy=NO_CACHE,
    retries=2,
    retry_delay_seconds=[2, 10],
    retry_condition_fn=retry_transient,
)
def data_health(
    run_id: str,
    lake: str,
    dataset_path: str,
    month: str,
    start: str,
    end: str,
    out_dir: str,
    data_root: str,
    profile: Profile,
) -> dict[str, Any]:
    """Measure, record and check days ``start..end``; the health document (raises DataError past ``[health]``)."""
    from prefect.artifacts import create_table_artifact

    from pincode.core.atomic import write_text_atomic
    from pincode.data.calibration_drift import HEALTH_FILE
    from pincode.data.health import health_metrics, health_rows, month_health
    from pincode.lake.health_config import check_health, health_failures
    from pincode.settings import DataPaths

    settings = settings_of(profile)
    paths = DataPaths(Path(data_root))
    health = month_health(
        lake, start, end, settings.dataset.max_gap_s, dataset_path, paths.retrains, paths.datasets, month
    )
    doc = {**health.to_dict(), "failures": health_failures(health.lake, settings.health)}
    path = Path(out_dir) / HEALTH_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(doc, indent=1) + "\n")
    tracker = settings.tracker()
    tracker.logger(run_id, "health.").log_metrics(health_metrics(doc), 0)
    tracker.log_artifact(run_id, path, "health")
    create_table_artifact(
        key="data-health", table=health_rows(doc), description=f"Data health of {month} ({start}..{end})"
    )
    get_run_logger().info(
        "data health of %s: %d rows in, %d quarantined, %d gaps, %d robots",
        month,
        doc["lake"]["rows_in"],
        doc["lake"]["rows_quarantined"],
        doc["lake"]["gaps"],
        doc["lake"]["robots_seen"],
    )
    check_health(health.lake, settings.health)
    return doc

"""Flow ``ingest-month``: one month of pose logs into the lake, then resampled to 1 Hz.

``ingest`` lands the month (one task: the library is the lake's single writer), ``check-day`` runs
per day as mapped tasks (read-only, in parallel on a Dask runner), ``resample-day`` per day in date
order. Cached tasks are keyed on the fingerprints of what they read (source files of the month,
the raw partitions around a day), their config and their code; a rerun after a crash reuses the
finished days and a changed day recomputes only what reads it.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
from pathlib import Path
from typing import Any, cast

from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE
from prefect.futures import PrefectFuture

from flows.caching import OutputChecked, files_fingerprint, lake_snapshot, retry_transient
from flows.pinned import Profile, pin, settings_of
from flows.runners import make_task_runner
from pincode.core.errors import DataError
from pincode.core.months import month_days
from pincode.lake.layout import POSES, day_dir

LAKE_CODE = ("pincode/lake", "schemas", "sql")
RESAMPLE_CODE = ("pincode/data", "sql")


def _summary(value: Any) -> dict[str, Any]:
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(cast(Any, value))  # an instance: the library's summaries
    return {"summary": str(value)}


def source_files_for(source: str, first: str, last: str) -> list[Path]:
    """Source files that may hold records of days ``first..last`` (by the range their name declares)."""
    from pincode.lake.ingest import run_range
    from pincode.lake.sources import discover, overlaps

    lo, hi = run_range(dt.date.fromisoformat(first), dt.date.fromisoformat(last))
    return [Path(s.path) for s in discover(source) if overlaps(s.declared, lo, hi)]


def _ingest_parts(p: dict[str, Any]) -> Any:

    cfg = settings_of(p["profile"]).ingest
    return (
        files_fingerprint(source_files_for(p["source"], p["first"], p["last"])),
        str(Path(p["lake"]).resolve()),
        p["first"],
        p["last"],
        cfg,
    )


@task(
    name="ingest",
    cache_policy=OutputChecked(parts=_ingest_parts, code=LAKE_CODE),
    persist_result=True,
    result_serializer="json",
    retries=2,
    retry_delay_seconds=[2, 10],
    retry_condition_fn=retry_transient,
)
def ingest_range(source: str, lake: str, first: str, last: str, profile: Profile) -> dict[str, Any]:
    """``pincode.lake.ingest.ingest`` of days ``first..last``: the lake's single writer (it locks the catalog)."""
    from pincode.core.progress import Progress
    from pincode.lake.ingest import ingest

    cfg = settings_of(profile).ingest
    summary = ingest(
        source,
        lake,
        cfg,
        start=dt.date.fromisoformat(first),
        end=dt.date.fromisoformat(last),
        progress=Progress("ingest", unit="files+days"),
    )
    parts = [day_dir(Path(lake), POSES, dt.date.fromisoformat(d)) for d in month_days(first[:7]) if first <= d <= last]
    return {"summary": _summary(summary), "outputs": [str(p) for p in parts if p.exists()]}


@task(name="ingest-plans", cache_policy=NO_CACHE, retries=2, retry_delay_seconds=[2, 10])
def ingest_plans_range(plans: str, lake: str, first: str, last: str) -> dict[str, Any]:
    """``pincode.lake.plans.ingest_plans`` of the plan files of days ``first..last`` (one day either side).

    Not cached: the files are small and a re-ingest rewrites the same rows.
    """
    from pincode.lake.plans import ingest_plans

    lo = dt.date.fromisoformat(first) - dt.timedelta(days=1)
    hi = dt.date.fromisoformat(last) + dt.timedelta(days=1)
    return dataclasses.asdict(ingest_plans(plans, lake, start=lo, end=hi))


@task(name="check-day", cache_policy=NO_CACHE)
def check_day(lake: str, day: str) -> dict[str, Any]:
    """Read-only check of one published day: ``{"day", "poses_rows", "quarantine_rows"}``
    (``pincode.lake.day_rows.day_rows``: the Parquet footers)."""
    from pincode.lake.day_rows import day_rows

    return dataclasses.asdict(day_rows(lake, day))


def _resample_parts(p: dict[str, Any]) -> Any:

    cfg = settings_of(p["profile"]).dataset_for(p["day"], p["day"])
    # the day and its neighbours: splines cross midnight and segments carry into the next day
    d = dt.date.fromisoformat(p["day"])
    near = [(d + dt.timedelta(days=k)).isoformat() for k in (-1, 0, 1)]
    return (
        lake_snapshot(p["lake"], "poses", near),
        str(Path(p["lake"]).resolve()),
        p["day"],
        cfg.max_gap_s,
        cfg.edge_pad_s,
    )


@task(
    name="resample-day",
    cache_policy=OutputChecked(parts=_resample_parts, code=RESAMPLE_CODE),
    persist_result=True,
    result_serializer="json",
    retries=2,
    retry_delay_seconds=[2, 10],
    retry_condition_fn=retry_transient,
)
def resample_day(lake: str, day: str, profile: Profile) -> dict[str, Any]:
    """``pincode.data.resample.resample_lake`` of one day (unchanged days are skipped by the library)."""
    from pincode.data.resample import resample_lake

    cfg = settings_of(profile).dataset_for(day, day)
    summary = resample_lake(lake, cfg)
    part = day_dir(Path(lake), "poses_1hz", dt.date.fromisoformat(day))
    return {"day": day, "summary": _summary(summary), "outputs": [str(part)] if part.exists() else []}


@flow(name="ingest-month", log_prints=True)
def ingest_month(
    month: str,
    source: str = "data/source/poses",
    lake: str = "data/lake",
    profile: Profile = "demo",
    plans: str = "",
) -> dict[str, Any]:
    """Ingest ``month`` (``YYYY-MM``) of ``source`` into ``lake``, check each day, resample each day.

    ``plans``: the folder of the optional plans table (waypoints with ``planned_ts`` and ``issued_ts``,
    docs/input-format.md); ``""`` (default) reads ``source``'s sibling folder ``plans`` when it exists, or
    ``source/plans`` when ``source`` is a simulator's output folder (its poses then from ``source/poses``;
    :func:`pincode.lake.plans.ingest_sources`), ``"none"`` skips it.

    ``ingest`` is one task (the library holds a lock on the lake's catalog while it writes);
    ``check-day`` runs per day in parallel (read-only); ``resample-day`` runs per day in date
    order, each waiting for the day before (its segments carry over midnight).
    Returns ``{"days": [days with data], "lake", "snapshot": fingerprint of poses_1hz,
    "ingest_cached": whether the ingest task was a cache hit, "ingest_run_id": the lake's run id}``.
    """
    from pincode.lake.plans import ingest_sources

    profile = pin(profile)  # read once (a name) or as the parent resolved it: every task below gets it
    logger = get_run_logger()
    days = month_days(month)
    pose_source, plan_source = ingest_sources(source, plans)
    state = ingest_range(pose_source, lake, days[0], days[-1], profile, return_state=True)
    ingested = state.result()
    logger.info("ingest (%s): %s", state.name, ingested["summary"])
    if plan_source is not None:
        planned = ingest_plans_range(str(plan_source), lake, days[0], days[-1])
        logger.info("plans: %s waypoints kept, quarantined %s", planned["rows_kept"], planned["rows_quarantined"])
    published = [d for d in days if day_dir(Path(lake), POSES, dt.date.fromisoformat(d)).is_dir()]
    checks = [f.result() for f in check_day.map(lake, published)]
    with_data = [c["day"] for c in checks if c["poses_rows"] > 0]
    if not with_data:
        raise DataError(f"ingest-month: no pose records for {month} in {source}")
    logger.info(
        "%d day(s) of %s with data; rows per day: %s",
        len(with_data),
        month,
        {c["day"]: c["poses_rows"] for c in checks if c["poses_rows"]},
    )
    previous: PrefectFuture[dict[str, Any]] | None = None
    futures = []
    for day in with_data:
        previous = resample_day.submit(
            lake, day, profile, return_state=False, wait_for=[previous] if previous else None
        )
        futures.append(previous)
    resampled = [f.result() for f in futures]
    logger.info("resampled %d day(s)", sum(1 for r in resampled if r["outputs"]))
    return {
        "days": with_data,
        "lake": lake,
        "snapshot": lake_snapshot(lake, "poses_1hz", with_data),
        "ingest_cached": state.name == "Cached",
        "ingest_run_id": ingested["summary"].get("run_id"),
    }


def run_with(task_runner: str):
    """``ingest_month`` on the task runner named by ``task_runner`` (see ``flows.runners``)."""
    return ingest_month.with_options(task_runner=make_task_runner(task_runner))

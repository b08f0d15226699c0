"""Flow ``build-dataset``: windows of one lake snapshot and config (DESIGN §4).

One task, ``build-dataset``, calls ``pincode.data.build.build_dataset`` for a day range of the
lake. It is cached on the fingerprint of the resampled partitions it reads, the dataset config and
the dataset code; the dataset id itself is the library's hash of (lake snapshot, config), and a
build with an existing id returns at once.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import flow, get_run_logger, task

from flows.caching import OutputChecked, lake_snapshot, retry_transient
from flows.pinned import Profile, pin, settings_of

DATASET_CODE = ("pincode/data", "sql")


def _config(profile: Profile, start: str | None, end: str | None):

    return settings_of(profile).dataset_for(start, end)


def _parts(p: dict[str, Any]) -> Any:
    cfg = _config(p["profile"], p.get("start"), p.get("end"))
    return (
        lake_snapshot(p["lake"], "poses_1hz"),
        lake_snapshot(p["lake"], "plans"),
        str(Path(p["lake"]).resolve()),
        str(Path(p["out_root"]).resolve()),
        cfg,
    )


@task(
    name="build-dataset",
    cache_policy=OutputChecked(parts=_parts, code=DATASET_CODE),
    persist_result=True,
    result_serializer="json",
    retries=2,
    retry_delay_seconds=[2, 10],
    retry_condition_fn=retry_transient,
)
def build_dataset_task(
    lake: str, out_root: str, profile: Profile, start: str | None = None, end: str | None = None
) -> dict[str, Any]:
    """``build_dataset`` for days ``start..end`` of ``lake``; returns id, path and manifest counts."""
    import json

    from pincode.core.progress import Progress
    from pincode.data.build import build_dataset

    progress = Progress("dataset build", unit="day steps (resample, then windows)")
    info = build_dataset(lake, out_root, _config(profile, start, end), progress=progress)
    progress.close()
    manifest_file = Path(info.path) / "manifest.json"
    manifest = json.loads(manifest_file.read_text()) if manifest_file.is_file() else {}
    return {
        "id": info.id,
        "path": str(info.path),
        "counts": manifest.get("splits", manifest.get("counts", {})),
        "outputs": [str(info.path)],
    }


@flow(name="build-dataset", log_prints=True)
def build_dataset_flow(
    lake: str = "data/lake",
    out_root: str = "data/datasets",
    profile: Profile = "demo",
    start: str | None = None,
    end: str | None = None,
) -> dict[str, Any]:
    """Build (or reuse) the dataset of ``lake`` days ``start..end``; returns ``{"id", "path", "counts", "cached"}``."""
    profile = pin(profile)  # read once: the task gets the resolved configuration
    state = build_dataset_task(lake, out_root, profile, start, end, return_state=True)
    result = state.result()
    get_run_logger().info("dataset %s at %s (%s): %s", result["id"], result["path"], state.name, result["counts"])
    return {**result, "cached": state.name == "Cached"}

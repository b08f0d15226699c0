"""Build a training dataset from a lake (DESIGN §4): resample, select windows, split, write.

Stages (each timed): ``resample`` (:func:`pincode.data.resample.resample_lake`, skips unchanged
days), ``select`` (top-N SQL per day, :mod:`pincode.data.windows`), ``series`` (the shared
float32 series, :mod:`pincode.data.series`), ``write`` (offsets, index, stats, manifest).

The dataset id is a hash of the lake snapshot (each ``poses_1hz`` partition's file name, size and
SHA-256, as recorded by the resampler and checked against the file size) and the config; a
folder ``OUT/<id>`` with a manifest means that build is done and is returned at once. A build is
staged in ``OUT/.tmp-<id>.*`` and swapped in atomically.

Layout of ``OUT/<id>`` (docs/architecture.md): ``manifest.json``, ``series.npy`` float32
``(rows, 5)``, ``windows_<split>.npy`` int64 ``(n_windows, N)`` row offsets, ``index.parquet``.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import shutil
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pandera.errors
import pyarrow as pa
import pyarrow.parquet as pq

from pincode.core.atomic import TMP_PREFIX, replace_dir_atomic, write_text_atomic
from pincode.core.channels import SERIES
from pincode.core.checksums import sha256_file
from pincode.core.errors import DataError
from pincode.core.memory import peak_rss_mb
from pincode.core.progress import Progress
from pincode.data.causal import CAUSAL_SERIES, write_causal_series
from pincode.data.config import DatasetConfig
from pincode.data.dataset_format import FORMAT, MANIFEST
from pincode.data.day_resampling import SIDECAR
from pincode.data.known_plans import PLANS_FILE
from pincode.data.partitions import digest, in_range, list_days
from pincode.data.resample import resample_lake
from pincode.data.series import plan_runs, write_series
from pincode.data.split import SPLITS, split_days
from pincode.data.stats import stats_from_rows
from pincode.data.windows import select_windows
from pincode.lake.duck import connect
from pincode.lake.layout import day_dir
from pincode.lake.plans import PLANS, read_lake_plans
from pincode.schemas.window_index import validate_window_index

DEPLOYABLE = 3
"""Version of the deployable inputs and window rules every build stores (2: windows clear of split
midnights by ``edge_pad_s``; 3: ``plans.parquet`` keeps the waypoints' ``kind``) (``causal_series.npy``;
``plans.parquet`` when the lake has plans), part of the dataset id."""


@dataclass(frozen=True)
class DatasetInfo:
    """A built dataset (or one found already built).

    Attributes:
        id: the dataset id (hash of lake snapshot and config).
        path: its folder ``OUT/<id>``.
        built: True when this call built it, False when it already existed.
        windows: split -> number of windows.
        robots: distinct robots in any window.
        skipped: window starts skipped, by reason.
        bytes: bytes on disk of the dataset folder.
        seconds: stage -> wall-clock seconds of this call.
        peak_rss_mb: the process's peak resident memory after the build [MiB].
    """

    id: str
    path: Path
    built: bool
    windows: dict[str, int]
    robots: int
    skipped: dict[str, int]
    bytes: int
    seconds: dict[str, float] = field(default_factory=dict)
    peak_rss_mb: float = 0.0

    def to_dict(self) -> dict:
        """JSON-able dict (``path`` as a string)."""
        out = dataclasses.asdict(self)
        out["path"] = str(self.path)
        return out

    def summary(self) -> str:
        """A few human-readable lines."""
        per_split = ", ".join(f"{k} {v}" for k, v in self.windows.items())
        skipped = ", ".join(f"{k} {v}" for k, v in self.skipped.items())
        stages = ", ".join(f"{k} {v:.2f}s" for k, v in self.seconds.items())
        state = "built" if self.built else "already built (no-op)"
        return (
            f"dataset {self.id} {state} at {self.path}\n"
            f"  windows: {per_split}; robots {self.robots}\n"
            f"  skipped starts: {skipped}\n"
            f"  bytes on disk: {self.bytes:,}; stages: {stages}; peak RSS {self.peak_rss_mb:.0f} MiB"
        )


def _folder_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.iterdir() if p.is_file())


def lake_snapshot(days: dict[dt.date, list[Path]]) -> list[list]:
    """``[[day, file, size, sha256], ...]`` of the ``poses_1hz`` partitions in ``days``."""
    out = []
    for day, files in days.items():
        try:
            side = json.loads((files[0].parent / SIDECAR).read_text(encoding="utf-8")).get("output", {})
        except (OSError, ValueError):
            side = {}
        for path in files:
            size = path.stat().st_size
            sha = side.get("sha256") if side.get("file") == path.name and side.get("size") == size else None
            out.append([day.isoformat(), path.name, size, sha or sha256_file(path)])
    return out


def plans_snapshot(lake: Path, days: list[dt.date]) -> list[list]:
    """``[[day, file, size, sha256], ...]`` of the lake's ``plans`` parts from the day before the
    first of ``days`` to the day after the last (empty: the lake has no plans there)."""
    if not days:
        return []
    out = []
    day, last = min(days) - dt.timedelta(days=1), max(days) + dt.timedelta(days=1)
    while day <= last:
        folder = day_dir(lake, PLANS, day)
        if folder.is_dir():
            for path in sorted(folder.glob("part-*.parquet")):
                out.append([day.isoformat(), path.name, path.stat().st_size, sha256_file(path)])
        day += dt.timedelta(days=1)
    return out


def dataset_id(snapshot: list[list], config: DatasetConfig, plans: list[list] | None = None) -> str:
    """16 hex digits identifying (lake snapshot, config, format, the plans known to the lake).

    ``history_s = 0`` is left out of the hash, so datasets built before history existed keep their id;
    ``workers`` always is (the resampler's partitions do not depend on it).
    """
    settings = dataclasses.asdict(config)
    del settings["workers"]
    if not settings["history_s"]:
        del settings["history_s"]
    doc = {"format": FORMAT, "snapshot": snapshot, "config": settings, "deployable": DEPLOYABLE}
    if plans:
        doc["plans"] = plans
    return digest(doc)


def _rows_of(files: list[Path]) -> int:
    try:
        side = json.loads((files[0].parent / SIDECAR).read_text(encoding="utf-8"))
        return int(side["rows"])
    except (OSError, ValueError, KeyError):
        return sum(pq.ParquetFile(p).metadata.num_rows for p in files)


def _info_from_manifest(path: Path, built: bool, seconds: dict[str, float]) -> DatasetInfo:
    m = json.loads((path / MANIFEST).read_text(encoding="utf-8"))
    return DatasetInfo(
        id=m["id"],
        path=path,
        built=built,
        windows={k: v["windows"] for k, v in m["splits"].items()},
        robots=m["robots"],
        skipped=m["skipped"],
        bytes=m["bytes"],
        seconds=seconds,
        peak_rss_mb=peak_rss_mb(),
    )


def build_dataset(
    lake: str | Path, out_root: str | Path, config: DatasetConfig, progress: Progress | None = None
) -> DatasetInfo:
    """Build (or find) the dataset of ``lake`` under ``config`` in ``out_root/<id>``.

    Raises:
        DataError: no data in the range, too few days to split, ``top_n`` larger than the fleet,
            no window with ``top_n`` eligible robots, or no train window.
    """
    lake, out_root = Path(lake), Path(out_root)
    seconds: dict[str, float] = {}
    t0 = time.monotonic()
    resampled = resample_lake(lake, config, progress=progress)
    seconds["resample"] = time.monotonic() - t0

    days = {d: f for d, f in in_range(list_days(lake, "poses_1hz"), *config.day_range).items() if _rows_of(f) > 0}
    if not days:
        raise DataError(f"lake {lake}: resampling left no 1 Hz samples in the range (every segment a single record?)")
    snapshot = lake_snapshot(days)
    plans = plans_snapshot(lake, list(days))
    ds_id = dataset_id(snapshot, config, plans)
    final = out_root / ds_id
    if (final / MANIFEST).is_file():
        return _info_from_manifest(final, built=False, seconds=seconds)

    splits = split_days(list(days), config)
    con = connect(threads=2)
    stage = out_root / f"{TMP_PREFIX}{ds_id}.{uuid.uuid4().hex[:8]}"
    try:
        t0 = time.monotonic()
        sel = select_windows(con, days, splits, config, progress=progress)
        seconds["select"] = time.monotonic() - t0
        if sel.n == 0:
            raise DataError(
                f"lake {lake}: no window of {config.window_s} s has {config.top_n} robots with a complete "
                f"segment (skipped starts: {sel.skipped}); lower --top-n or --window"
            )
        rank = {s: i for i, s in enumerate(SPLITS)}
        order = np.lexsort((sel.start_s, np.array([rank[s] for s in sel.split])))
        start_s, split = sel.start_s[order], sel.split[order]
        robot_ids, distance, segment_ids = sel.robot_ids[order], sel.distance_m[order], sel.segment_ids[order]
        counts = {s: int((split == s).sum()) for s in SPLITS if (split == s).any()}
        if "train" not in counts:
            raise DataError(f"lake {lake}: no train window (windows per split: {counts}); add training days")

        t0 = time.monotonic()
        stage.mkdir(parents=True)
        runs = plan_runs(start_s, split, robot_ids, segment_ids, config.window_s, SPLITS, config.history_s)
        write_series(con, stage / "series.npy", runs, days)
        seconds["series"] = time.monotonic() - t0

        t0 = time.monotonic()
        causal_rows = write_causal_series(lake, runs, stage / CAUSAL_SERIES, config.max_gap_s)
        plan_rows = _store_plans(lake, stage, list(days), robot_ids) if plans else 0
        seconds["deployable"] = time.monotonic() - t0

        t0 = time.monotonic()
        series = np.load(stage / "series.npy", mmap_mode="r")
        a, b = runs.split_rows["train"]
        # history rows (possibly NaN) are left out: the stats are those of the train windows' samples
        stats = stats_from_rows(np.asarray(series[a:b])[runs.window_rows[a:b]] if config.history_s else series[a:b])
        del series
        first_id, split_meta = 0, {}
        for name in SPLITS:
            if name not in counts:
                continue
            mask = split == name
            np.save(stage / f"windows_{name}.npy", runs.slot_offset[mask])
            split_meta[name] = {
                "windows": counts[name],
                "first_window_id": first_id,
                "days": sorted(d.isoformat() for d, s in splits.items() if s == name),
                "series_rows": list(runs.split_rows[name]),
            }
            first_id += counts[name]
        index = pd.DataFrame(
            {
                "window_id": np.arange(start_s.shape[0], dtype=np.int64),
                "split": pd.Series(split.astype(str), dtype=str),
                "start_ts": pd.to_datetime(start_s, unit="s", utc=True).as_unit("us"),
                "robot_ids": [list(map(str, r)) for r in robot_ids],
                "distance_m": [list(map(float, d)) for d in distance],
                "segment_ids": [list(map(int, s)) for s in segment_ids],
            }
        )
        try:
            validate_window_index(index, top_n=config.top_n, slide_s=config.slide_s)
        except pandera.errors.SchemaErrors as exc:
            raise DataError(
                f"dataset {ds_id}: the window index breaks its schema (a bug; nothing was published): "
                f"{exc.failure_cases[['check', 'failure_case']].head(5).to_dict('records')}"
            ) from exc
        pq.write_table(pa.Table.from_pandas(index, preserve_index=False), stage / "index.parquet")
        manifest = {
            "format": FORMAT,
            "id": ds_id,
            "created_utc": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "lake": str(lake),
            "lake_snapshot": digest(snapshot),
            "partitions": snapshot,
            "config": dataclasses.asdict(config),
            "window_s": config.window_s,
            "slide_s": config.slide_s,
            "top_n": config.top_n,
            "history_s": config.history_s,
            "channels": list(SERIES),
            "series_rows": runs.rows,
            "runs": int(runs.start_s.shape[0]),
            "splits": split_meta,
            "robots": int(np.unique(robot_ids.astype(str)).shape[0]),
            "skipped": sel.skipped,
            "stats": stats.to_dict(),
            "resample": resampled.to_dict(),
            "deployable": {
                "version": DEPLOYABLE,
                "causal_series": CAUSAL_SERIES,
                "causal_rows": causal_rows,
                "plans": PLANS_FILE if plans else None,
                "plan_rows": plan_rows,
                "plans_snapshot": digest(plans) if plans else None,
            },
        }
        seconds["write"] = time.monotonic() - t0
        manifest["seconds"] = seconds
        manifest["peak_rss_mb"] = peak_rss_mb()
        manifest["bytes"] = _folder_bytes(stage)
        write_text_atomic(stage / MANIFEST, json.dumps(manifest, indent=1))
        manifest["bytes"] = _folder_bytes(stage)  # the manifest counts itself (within a few bytes)
        write_text_atomic(stage / MANIFEST, json.dumps(manifest, indent=1))
        replace_dir_atomic(stage, final)
    finally:
        con.close()
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
    _store_calibration(final)
    if plans:
        t0 = time.monotonic()
        _store_plan_reading(final)
        seconds["plan_reading"] = time.monotonic() - t0
    return _info_from_manifest(final, built=True, seconds=seconds)


def _store_plan_reading(folder: Path) -> None:
    """Fit how the plans are read (lag, slowest run) on the train days, stored as ``plan_reading.json``."""
    from pincode.data.loader import open_dataset
    from pincode.data.plan_reading import load_or_fit_plan_reading

    load_or_fit_plan_reading(open_dataset(folder))


def _store_plans(lake: Path, stage: Path, days: list[dt.date], robot_ids: np.ndarray) -> int:
    """Copy the lake's plan waypoints of the dataset's robots and days (one day either side) to
    ``stage/plans.parquet``; returns the rows written."""
    frame = read_lake_plans(lake, min(days) - dt.timedelta(days=1), max(days) + dt.timedelta(days=1))
    frame = frame[frame["robot_id"].isin(set(np.unique(robot_ids.astype(str))))]
    pq.write_table(pa.Table.from_pandas(frame, preserve_index=False), stage / PLANS_FILE)
    return len(frame)


def _store_calibration(folder: Path) -> None:
    """Fit the odometry calibration on the train days and store it beside the stats (``calibration.json``).

    Derived data, like the stats: the calibrated-unicycle baselines read it instead of refitting.
    """
    from pincode.data.calibration import load_or_fit_calibration
    from pincode.data.loader import open_dataset

    load_or_fit_calibration(open_dataset(folder))

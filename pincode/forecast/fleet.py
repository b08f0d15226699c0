"""The 100-robot evaluation (paper Table III): 10-robot models on windows of a whole floor.

A fleet dataset is an ordinary dataset built with ``--top-n 100`` (every window holds the floor's
R robots). Every model sees the same windows, horizons and controls, as in :mod:`pincode.eval.evaluate`;
a PINCoDE model goes through :class:`pincode.forecast.service.Forecaster`, the same code that serves
``pincode forecast`` and the MLflow pyfunc:

- ``joint`` (N robots): each window's floor in balanced spatial groups of N on the initial
  positions, all groups in one batched call (:mod:`pincode.data.grouping`);
- ``per_robot``: the R robots of a window in one call.

Zero-shot models are the 10-robot ones as trained; fine-tuned ones come from
:func:`pincode.train.finetune.finetune_fleet`. Their names carry the suffix ``_finetuned``.

Planned vs logged controls: with the simulator's plan folder (``plans/plans_YYYY-MM-DD.parquet``),
each window's robots (``index.parquet``: ``start_ts`` and ``robot_ids`` in slot order) get reference
controls from their plans (:mod:`pincode.data.plan_controls`), read both ways (``plan_rest``: rest to rest
with :class:`~pincode.data.plan_controls.PlanKinematics`; ``plan_constant``: constant rates per leg), and
the same models forecast from them; the truth stays the logged poses.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from pincode.core.channels import POSE
from pincode.core.errors import DataError
from pincode.data.batch import WindowBatch
from pincode.data.plan_controls import PlanKinematics, controls_from_waypoints
from pincode.eval.config import EvalConfig
from pincode.eval.evaluate import EvalResult, _strided, check_horizons, dataset_window_s, evaluate_batches
from pincode.model.history import history_needed_s

FINETUNED = "_finetuned"
"""Suffix of a fine-tuned model's name (``pincode_joint_finetuned``)."""
EPOCH = pd.Timestamp(0, tz="UTC")
READINGS = ("plan_rest", "plan_constant")
"""The two readings of a plan (see :mod:`pincode.data.plan_controls`)."""


@dataclass(frozen=True)
class FleetResult:
    """Table III and the planned-vs-logged comparison on one fleet dataset."""

    logged: EvalResult
    """Every model (zero-shot, fine-tuned, unicycle) from the logged controls."""
    planned: dict[str, EvalResult] = field(default_factory=dict)
    """Plan reading (``plan_rest``, ``plan_constant``) -> the models from plan-derived controls."""
    groups_per_window: int = 0
    """Spatial groups a joint model splits each window into (0: no joint model)."""
    group_size: int = 0
    """Robots per group of the joint model."""
    plan_coverage: dict[str, float] = field(default_factory=dict)
    """Plan reading -> share of (window, robot) pairs whose plan moves the robot within the horizon
    (non-zero controls; the constant reading also crawls through long idle legs)."""

    def to_json(self) -> dict[str, Any]:
        """``{"dataset", "split", "windows", "robots", "moving_fraction": {H: f}, "models": {...},
        "planned": {READING: {"models": ...}}, "group_size", "groups_per_window", "plan_coverage"}``."""
        doc = self.logged.to_json()
        doc["moving_fraction"] = moving_fraction(self.logged)
        doc["group_size"], doc["groups_per_window"] = self.group_size, self.groups_per_window
        doc["plan_coverage"] = self.plan_coverage
        doc["planned"] = {
            reading: {"models": r.to_json()["models"], "windows": r.windows} for reading, r in self.planned.items()
        }
        return doc


def moving_fraction(result: EvalResult) -> dict[str, float]:
    """Horizon -> share of trajectories (robot in a window) that moved (same for every model)."""
    first = next(iter(result.models.values()))
    total = result.windows * result.robots
    return {str(h): m.moving / total for h, m in first.metrics.items()}


def fleet_models(models: Mapping[str, Any]) -> dict[str, Any]:
    """PINCoDE models (they have a ``vector_field`` and a ``config.layout``) wrapped in the floor
    :class:`~pincode.forecast.service.Forecaster`; others (baselines, already wrapped models) as they are."""
    from pincode.forecast.service import Forecaster

    def is_pincode(m: Any) -> bool:
        return hasattr(m, "vector_field") and getattr(getattr(m, "config", None), "layout", None) is not None

    return {name: Forecaster(m, source=name) if is_pincode(m) else m for name, m in models.items()}


def evaluate_fleet(
    models: Mapping[str, Any],
    dataset_path: str | Path,
    horizons_s: Iterable[int],
    split: str = "val",
    config: EvalConfig | None = None,
    plans_dir: str | Path | None = None,
    kinematics: PlanKinematics | None = None,
    progress: Callable[[int], None] | None = None,
) -> FleetResult:
    """Evaluate 10-robot models (and baselines) on the windows of a fleet dataset.

    Args:
        models: name -> model (``forecast(initial_pose, controls, dt_s)`` contract); PINCoDE models are grouped
            as their layout needs.
        dataset_path: a dataset built with ``--top-n`` R (e.g. 100).
        horizons_s: horizons [s] (must fit the windows).
        split, config: as :func:`pincode.eval.evaluate.evaluate` (``stride``, ``max_windows``, ``batch_size``).
        plans_dir: the simulator's ``plans/`` folder; when given, the planned-vs-logged comparison runs
            for every PINCoDE model and the unicycle.
        kinematics: limits of the rest-to-rest plan reading (default :class:`PlanKinematics`).
        progress: called with the windows done after each batch.

    Raises:
        DataError: a horizon longer than the windows, a joint model larger than the windows' fleet,
            or no windows.
    """
    from pincode.data.loader import open_dataset

    config = config or EvalConfig()
    dataset = open_dataset(dataset_path)
    horizons = check_horizons(horizons_s, dataset_window_s(dataset))
    wrapped = fleet_models(models)
    joint = [m for m in wrapped.values() if getattr(m, "joint", False)]
    group_size = joint[0].group_size if joint else 0
    if group_size and group_size > dataset.top_n:
        raise DataError(
            f"the joint model needs groups of {group_size} robots; dataset {dataset.id} has {dataset.top_n} per window"
        )
    history_s = max((history_needed_s(m) for m in wrapped.values()), default=0)
    logged = evaluate_batches(
        wrapped,
        _batches(dataset, split, max(horizons), config, history_s),
        horizons,
        dataset_id=dataset.id,
        split=split,
        window_s=dataset.window_s,
        config=config,
        progress=progress,
    )
    planned: dict[str, EvalResult] = {}
    coverage: dict[str, float] = {}
    if plans_dir is not None:
        plans = read_plans(plans_dir)
        index = _split_index(dataset, split)
        chosen = {n: m for n, m in wrapped.items() if n.startswith("pincode") or n == "unicycle"}
        readings = {"plan_rest": kinematics or PlanKinematics(), "plan_constant": None}
        for reading, kin in readings.items():
            stats: dict[str, int] = {}
            batches = _planned_batches(
                _batches(dataset, split, max(horizons), config, history_s), index, plans, kin, stats
            )
            planned[reading] = evaluate_batches(
                chosen,
                batches,
                horizons,
                dataset_id=dataset.id,
                split=split,
                window_s=dataset.window_s,
                config=config,
                progress=progress,
            )
            coverage[reading] = stats["covered"] / max(stats["pairs"], 1)
    groups = -(-dataset.top_n // group_size) if group_size else 0
    return FleetResult(logged, planned, groups, group_size, coverage)


def _batches(dataset: Any, split: str, horizon_s: int, config: EvalConfig, history_s: int = 0) -> Iterator[WindowBatch]:
    """The evaluated windows of ``split`` (every ``config.stride``-th), with ``history_s`` of each robot's past."""
    if config.stride > 1:
        return _strided(dataset, split, horizon_s, config.batch_size, config.stride, history_s)
    extra = {"history_s": history_s} if history_s else {}
    return dataset.batches(split, horizon_s, config.batch_size, shuffle=False, **extra)


# ---- plans -----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Plans:
    """Every robot's plan waypoints, time-sorted: robot_id -> (``(K, 3)`` x, y, theta; ``(K,)`` epoch seconds)."""

    by_robot: dict[str, tuple[np.ndarray, np.ndarray]]


def read_plans(plans_dir: str | Path) -> Plans:
    """Read ``plans_*.parquet`` of a simulator output (``robot_id, x, y, theta, planned_ts``, DESIGN §7)."""
    folder = Path(plans_dir)
    files = sorted(folder.glob("plans_*.parquet"))
    if not files:
        raise DataError(f"--plans: no plans_*.parquet in {folder} (the simulator writes OUT/plans/)")
    frames = []
    for f in files:
        frame = pd.read_parquet(f, columns=None)
        missing = [c for c in ("robot_id", "x", "y", "theta", "planned_ts") if c not in frame.columns]
        if missing:
            raise DataError(f"{f}: missing plan column(s) {', '.join(missing)}")
        frames.append(frame[["robot_id", "x", "y", "theta", "planned_ts"]])
    plans = pd.concat(frames, ignore_index=True)
    seconds = (pd.to_datetime(plans["planned_ts"], utc=True) - EPOCH).dt.total_seconds().to_numpy()
    plans = plans.assign(_s=seconds).sort_values(["robot_id", "_s"], kind="stable")
    plans = plans.drop_duplicates(["robot_id", "_s"], keep="last")
    by_robot = {
        str(robot): (g[list(POSE)].to_numpy(np.float64), g["_s"].to_numpy(np.float64))
        for robot, g in plans.groupby("robot_id", sort=False)
    }
    return Plans(by_robot)


def _split_index(dataset: Any, split: str) -> pd.DataFrame:
    """``index.parquet`` rows of ``split`` indexed by window id: ``start_s`` (epoch seconds), ``robot_ids``."""
    index = pd.read_parquet(
        Path(dataset.path) / "index.parquet", columns=["window_id", "split", "start_ts", "robot_ids"]
    )
    index = index[index["split"] == split].set_index("window_id")
    start = pd.to_datetime(index["start_ts"], utc=True)
    return pd.DataFrame(
        {"start_s": (start - EPOCH).dt.total_seconds(), "robot_ids": index["robot_ids"]}, index=index.index
    )


def plan_controls(
    plans: Plans, robot_ids: Iterable[str], start_s: float, horizon_s: int, kinematics: PlanKinematics | None
) -> tuple[np.ndarray, int]:
    """``(R, H+1, 2)`` plan-derived ``v, omega`` of one window, and how many robots the plan moves in it.

    A robot's plan is cut to the waypoint before ``start_s`` through the first one after the horizon;
    a robot without waypoints there stands (zeros).
    """
    robot_ids = list(robot_ids)
    out = np.zeros((len(robot_ids), horizon_s + 1, 2))
    covered = 0
    end = start_s + horizon_s + 1
    for i, robot in enumerate(robot_ids):
        plan = plans.by_robot.get(str(robot))
        if plan is None:
            continue
        waypoints, times = plan
        lo = max(int(np.searchsorted(times, start_s, side="right")) - 1, 0)
        hi = min(int(np.searchsorted(times, end, side="left")) + 1, len(times))
        if hi - lo < 2 or times[lo] >= end or times[hi - 1] <= start_s:
            continue
        out[i] = controls_from_waypoints(waypoints[lo:hi], times[lo:hi], start_s, horizon_s, kinematics)
        covered += int(np.abs(out[i]).max() > 1e-9)
    return out, covered


def _planned_batches(
    batches: Iterable[WindowBatch],
    index: pd.DataFrame,
    plans: Plans,
    kinematics: PlanKinematics | None,
    stats: dict[str, int],
) -> Iterator[WindowBatch]:
    """The batches with their controls replaced by plan-derived ones (truth and initial poses kept)."""
    stats.setdefault("pairs", 0)
    stats.setdefault("covered", 0)
    for batch in batches:
        horizon = batch.horizon_s
        controls = np.empty(tuple(batch.controls.shape), dtype=np.float32)
        for b, wid in enumerate(batch.window_id.tolist()):
            if wid not in index.index:
                raise DataError(f"window {wid} is not in the dataset's index.parquet")
            row = index.loc[wid]
            robots = list(row["robot_ids"])
            if len(robots) != batch.poses.shape[1]:
                raise DataError(
                    f"window {wid}: index lists {len(robots)} robots, the tensors hold {batch.poses.shape[1]}"
                )
            controls[b], covered = plan_controls(plans, robots, float(row["start_s"]), horizon, kinematics)
            stats["pairs"] += len(robots)
            stats["covered"] += covered
        yield WindowBatch(batch.poses, torch.from_numpy(controls), batch.window_id, batch.dt_s, batch.history)


# ---- the CLI's entry (pincode evaluate --fleet-dataset) ---------------------------------------------------
def run_fleet(
    models: Mapping[str, Any],
    finetuned: Iterable[str | Path],
    dataset_path: str | Path,
    config: EvalConfig,
    plans_dir: str | Path | None = None,
    stride: int | None = None,
    quiet: bool = True,
) -> FleetResult:
    """Table III from what ``pincode evaluate`` loaded: its PINCoDE models (zero-shot), the models under each
    ``finetuned`` folder (named ``<name>_finetuned``) and the unicycle, on ``config.horizons_s`` that fit."""
    import dataclasses

    from pincode.baselines.registry import analytic_baseline
    from pincode.core.progress import Progress
    from pincode.data.loader import open_dataset
    from pincode.eval.models import load_models

    chosen = {
        n: m for n, m in models.items() if n.startswith("pincode") and "@" not in n and hasattr(m, "vector_field")
    }
    for path in finetuned:
        found, _, _ = load_models(path, None, config.device)
        pincode_found = {n: m for n, m in found.items() if n.startswith("pincode") and hasattr(m, "vector_field")}
        if not pincode_found:
            raise DataError(f"--finetuned: no PINCoDE model under {path}")
        for name, m in pincode_found.items():
            if name + FINETUNED in chosen:
                raise DataError(f"--finetuned: two fine-tuned {name} models (the second under {path})")
            chosen[name + FINETUNED] = m
    if not chosen:
        raise DataError("--fleet-dataset: no PINCoDE model to evaluate (give --model and/or --finetuned)")
    chosen["unicycle"] = analytic_baseline("unicycle")
    dataset = open_dataset(dataset_path)
    horizons = tuple(h for h in config.horizons_s if h <= dataset.window_s)
    fleet_config = dataclasses.replace(config, stride=stride or config.stride)
    n = -(-dataset.n_windows(config.split) // fleet_config.stride)
    n = min(n, config.max_windows or n)
    bar = Progress(
        "evaluate fleet windows", total=n * (3 if plans_dir is not None else 1), unit="windows", enabled=not quiet
    )
    return evaluate_fleet(chosen, dataset_path, horizons, config.split, fleet_config, plans_dir, progress=bar.update)

"""Evaluate forecasters on a dataset split: the same windows, horizons and controls for every model.

:func:`evaluate` opens a dataset, checks the horizons against its window length, streams the
split's windows once (each batch is forecast by every model over the longest horizon; shorter
horizons read the prefix) and returns an :class:`EvalResult` whose :meth:`~EvalResult.to_json` is
the evaluation JSON of DESIGN §6. :func:`evaluate_batches` is the same over any iterable of
:class:`~pincode.data.batch.WindowBatch` (tests, other sources).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pincode.core.atomic import write_text_atomic
from pincode.core.errors import DataError
from pincode.data.batch import WindowBatch
from pincode.eval.config import EvalConfig
from pincode.eval.metrics import HorizonMetrics, MetricAccumulator, horizon_steps
from pincode.eval.plan_situation import plan_ahead_s, plan_situations, situation_counts, split_by_situation
from pincode.model.history import history_kwargs, history_needed_s, reads_plan_context


@dataclass(frozen=True)
class Examples:
    """A few validation windows kept for the trajectory figure (numpy, site frame)."""

    window_id: np.ndarray
    """``(k,)`` window ids."""
    truth: np.ndarray
    """``(k, R, T, 3)`` ground-truth poses over the longest horizon."""
    predictions: dict[str, np.ndarray]
    """Model name -> ``(k, R, T, 3)`` forecast poses."""


@dataclass(frozen=True)
class ModelResult:
    """One model's evaluation."""

    name: str
    """Evaluation name (DESIGN §6)."""
    metrics: dict[int, HorizonMetrics]
    """Horizon [s] -> metrics."""
    params: int | None
    """Trainable / active parameters (the CDE's vector field for PINCoDE), None for analytical models."""
    seconds: float
    """Wall time spent forecasting [s]."""
    info: dict[str, Any] = field(default_factory=dict)
    """Free-form provenance (artifact folder, training horizon, ...)."""


@dataclass(frozen=True)
class EvalResult:
    """Every model's metrics on one dataset split."""

    dataset: str
    """Dataset id."""
    split: str
    """Split evaluated."""
    windows: int
    """Windows evaluated (the same for every model)."""
    robots: int
    """Robots per window."""
    horizons_s: tuple[int, ...]
    """Horizons scored [s], ascending."""
    models: dict[str, ModelResult]
    """Name -> result, in evaluation order."""
    dt_s: float = 1.0
    """Sample spacing [s]."""
    moving_threshold_m: float = 0.5
    """Displacement from the start above which a robot counted as moving [m]."""
    aliases: dict[str, str] = field(default_factory=dict)
    """Alias -> model name (``pincode`` -> the profile's layout); aliases are repeated in the JSON."""
    examples: Examples | None = None
    """Windows kept for the trajectory figure (not in the JSON)."""
    window_ids: np.ndarray | None = None
    """``(windows,)`` int64 ids of the windows scored, in scoring order (rows of ``index.parquet``)."""
    uncertainty: dict[str, Any] | None = None
    """The intervals (:meth:`pincode.eval.uncertainty.BootstrapResult.to_json`), None when off."""
    split_days: list[str] = field(default_factory=list)
    """Days (``YYYY-MM-DD``) of the split, from the dataset manifest."""
    controls: str = "logged"
    """The inputs every model was fed: ``known`` (at the forecast start) or ``logged`` (hindsight)."""
    plan_coverage: float | None = None
    """With ``known`` inputs: the mean share of the horizon that a plan known at the start covered."""
    plan_ahead_s: np.ndarray | None = None
    """With ``known`` inputs: ``(windows * robots,)`` seconds of known plan ahead of each trajectory's start
    (``inf``: at least the horizon read), in trajectory order (:mod:`pincode.eval.plan_situation`)."""
    start_speed_mps: np.ndarray | None = None
    """With ``known`` inputs: ``(windows * robots,)`` the newest record's speed at each start [m/s]."""
    partial_history: np.ndarray | None = None
    """``(windows * robots,)`` bool in trajectory order: the robot's history before the start (what the
    models with a history encoder read) has a gap (a new robot, the first minutes of a day or after a
    gap); None when no model read a history."""

    def history_split(self, name: str, horizon_s: int) -> tuple[float | None, float | None]:
        """ADE@``horizon_s`` of model ``name`` over the robots with a partial and with a full history."""
        if self.partial_history is None:
            return None, None
        traj = self.models[name].metrics[horizon_s].trajectory_ade_m
        mask = self.partial_history
        return (
            float(traj[mask].mean()) if mask.any() else None,
            float(traj[~mask].mean()) if (~mask).any() else None,
        )

    def plan_split(self, name: str, horizon_s: int) -> dict[str, float | None] | None:
        """ADE@``horizon_s`` of model ``name`` in each plan situation
        (:data:`~pincode.eval.plan_situation.PLAN_SITUATIONS`); None without known inputs."""
        if self.plan_ahead_s is None or self.start_speed_mps is None:
            return None
        traj = self.models[name].metrics[horizon_s].trajectory_ade_m
        return split_by_situation(traj, plan_situations(self.plan_ahead_s, self.start_speed_mps, horizon_s))

    def plan_counts(self, horizon_s: int) -> dict[str, int] | None:
        """Trajectories in each plan situation at ``horizon_s``; None without known inputs."""
        if self.plan_ahead_s is None or self.start_speed_mps is None:
            return None
        return situation_counts(plan_situations(self.plan_ahead_s, self.start_speed_mps, horizon_s))

    def window_errors(self, name: str, horizon_s: int) -> np.ndarray:
        """``(windows,)`` per-window ADE@``horizon_s`` [m] of model ``name`` (mean over the window's robots)."""
        return self.models[name].metrics[horizon_s].trajectory_ade_m.reshape(self.windows, self.robots).mean(axis=1)

    def to_json(self) -> dict[str, Any]:
        """DESIGN §6: ``{"dataset", "split", "windows", "horizons_s", "models": {NAME: {"ade_m", "fde_m", ...}}}``.

        Each model also carries ``heading_rad``, ``ade_moving_m``, ``ade_standing_m``,
        ``moving_trajectories``, ``trajectory_ade_m`` (quantiles), ``params`` and ``seconds``;
        metric dicts are keyed by the horizon in seconds as a string.
        """
        models: dict[str, Any] = {}
        for name, res in self.models.items():
            per = {str(h): m for h, m in res.metrics.items()}
            models[name] = {
                "ade_m": {h: m.ade_m for h, m in per.items()},
                "fde_m": {h: m.fde_m for h, m in per.items()},
                "heading_rad": {h: m.heading_rad for h, m in per.items()},
                "ade_moving_m": {h: m.ade_moving_m for h, m in per.items()},
                "ade_standing_m": {h: m.ade_standing_m for h, m in per.items()},
                "moving_trajectories": {h: m.moving for h, m in per.items()},
                **(
                    {
                        "ade_partial_history_m": {str(h): self.history_split(name, h)[0] for h in res.metrics},
                        "ade_full_history_m": {str(h): self.history_split(name, h)[1] for h in res.metrics},
                    }
                    if self.partial_history is not None
                    else {}
                ),
                **(
                    {"ade_by_plan_m": {str(h): self.plan_split(name, h) for h in res.metrics}}
                    if self.plan_ahead_s is not None
                    else {}
                ),
                "trajectory_ade_m": {h: m.quantiles() for h, m in per.items()},
                "params": res.params,
                "seconds": res.seconds,
                "info": res.info,
            }
            if self.uncertainty is not None and name in self.uncertainty["models"]:
                models[name].update(self.uncertainty["models"][name])
        for alias, target in self.aliases.items():
            if target in models and alias not in models:
                models[alias] = dict(models[target], alias_of=target)
        doc = {
            "dataset": self.dataset,
            "split": self.split,
            "split_days": list(self.split_days),
            "windows": self.windows,
            "robots": self.robots,
            "trajectories": self.windows * self.robots,
            "horizons_s": list(self.horizons_s),
            "controls": self.controls,
            "dt_s": self.dt_s,
            "moving_threshold_m": self.moving_threshold_m,
            "models": models,
        }
        if self.plan_coverage is not None:
            doc["plan_coverage"] = self.plan_coverage
        if self.plan_ahead_s is not None:
            doc["plan_trajectories"] = {str(h): self.plan_counts(h) for h in self.horizons_s}
        if self.partial_history is not None:
            doc["partial_history_trajectories"] = int(self.partial_history.sum())
        if self.uncertainty is not None:
            doc["uncertainty"] = {k: v for k, v in self.uncertainty.items() if k != "models"}
        return doc

    def save_json(self, path: str | Path) -> Path:
        """Write :meth:`to_json` to ``path`` atomically."""
        write_text_atomic(path, json.dumps(self.to_json(), indent=2, sort_keys=False) + "\n")
        return Path(path)


def scored_horizons(model: Any, horizons: tuple[int, ...]) -> tuple[int, ...]:
    """The ``horizons`` a model is scored at: all, or for a model trained to ``trained_horizon_s``
    (the learned baselines) only those up to it, forecast at that length (a transformer's early
    steps depend on how long the decoded sequence is). At least the shortest horizon."""
    limit = getattr(model, "trained_horizon_s", None)
    if not limit:
        return horizons
    return tuple(h for h in horizons if h <= limit) or horizons[:1]


def parameters_of(model: Any) -> int | None:
    """Active parameters: what a PINCoDE's CDE stage trains (its vector field and history encoder: the count
    the learned baselines are matched to), a module's trainable parameters, None otherwise."""
    if hasattr(model, "n_parameters") and hasattr(model, "vector_field"):
        try:
            return int(model.n_parameters("active"))
        except (KeyError, TypeError):  # a model without the "active" count
            return int(model.n_parameters("vector_field"))
    if isinstance(model, torch.nn.Module):
        return sum(p.numel() for p in model.parameters())
    return None


def check_horizons(horizons_s: Iterable[int], window_s: int, dt_s: float = 1.0) -> tuple[int, ...]:
    """Sorted unique horizons; :class:`DataError` when one is longer than the ``window_s`` of data."""
    horizons = tuple(sorted({int(h) for h in horizons_s}))
    if not horizons:
        raise DataError("no horizons to evaluate")
    for h in horizons:
        horizon_steps(h, dt_s)
    too_long = [h for h in horizons if h > window_s]
    if too_long:
        raise DataError(
            f"horizon(s) {', '.join(map(str, too_long))} s are longer than the dataset's "
            f"{window_s} s windows; the longest that can be evaluated is {window_s} s"
        )
    return horizons


def evaluate_batches(
    models: Mapping[str, Any],
    batches: Iterable[WindowBatch],
    horizons_s: Iterable[int],
    *,
    dataset_id: str,
    split: str = "val",
    window_s: int | None = None,
    config: EvalConfig | None = None,
    aliases: Mapping[str, str] | None = None,
    info: Mapping[str, dict[str, Any]] | None = None,
    progress: Callable[[int], None] | None = None,
) -> EvalResult:
    """Score every model on the same batches; see :func:`evaluate`.

    ``window_s`` (the data's length) bounds the horizons; when None the first batch's length does.
    ``progress(n_windows)`` is called after each batch.
    """
    config = config or EvalConfig()
    if not models:
        raise DataError("no models to evaluate")
    horizons = tuple(sorted({int(h) for h in horizons_s}))
    if window_s is not None:
        horizons = check_horizons(horizons, window_s)
    longest = max(horizons) if horizons else 0
    accs: dict[str, MetricAccumulator] = {}
    seconds = dict.fromkeys(models, 0.0)
    windows, robots, dt_s = 0, 0, 1.0
    window_ids: list[np.ndarray] = []
    coverage: list[float] = []
    ahead: list[np.ndarray] = []
    start_speed: list[np.ndarray] = []
    partial: list[np.ndarray] = []
    candidates: list[tuple[float, np.ndarray, np.ndarray, dict[str, np.ndarray]]] = []
    for batch in batches:
        if window_s is None and not accs:
            horizons = check_horizons(horizons, batch.horizon_s, batch.dt_s)
            longest = max(horizons)
        if not accs:
            dt_s, robots = batch.dt_s, batch.poses.shape[1]
            scored = {name: scored_horizons(model, horizons) for name, model in models.items()}
            accs = {name: MetricAccumulator(scored[name], dt_s, config.moving_threshold_m) for name in models}
        if config.max_windows and windows >= config.max_windows:
            break
        if config.max_windows:
            keep = config.max_windows - windows
            if batch.poses.shape[0] > keep:
                batch = batch.windows(slice(0, keep))
        if batch.horizon_s < longest:
            raise DataError(f"a batch covers {batch.horizon_s} s, shorter than the longest horizon {longest} s")
        read_s = batch.horizon_s  # the horizon the plan coverage is of (a prefix keeps it)
        batch = batch.prefix(longest).to(config.device)
        predictions = {}
        for name, model in models.items():
            own = batch.prefix(max(scored[name])) if max(scored[name]) < longest else batch
            started = time.perf_counter()
            with torch.no_grad():
                if hasattr(model, "forecast_windows"):  # needs the windows' robot ids (per-robot calibration)
                    pred = model.forecast_windows(own.initial_pose, own.controls, own.dt_s, own.window_id)
                elif history_needed_s(model) or reads_plan_context(model):  # each robot's past, its plans' context
                    pred = model.forecast(
                        own.initial_pose, own.controls, own.dt_s, **history_kwargs(own, reads_plan_context(model))
                    )
                else:
                    pred = model.forecast(own.initial_pose, own.controls, own.dt_s)
            seconds[name] += time.perf_counter() - started
            if tuple(pred.shape) != tuple(own.poses.shape):
                raise DataError(f"model {name} returned poses {tuple(pred.shape)}, expected {tuple(own.poses.shape)}")
            if not torch.isfinite(pred).all():
                raise DataError(f"model {name} returned non-finite poses")
            accs[name].update(pred, own.poses)
            if own is batch:
                predictions[name] = pred
        if config.examples:
            candidates.append(_most_moving(batch, predictions))
        windows += batch.poses.shape[0]
        window_ids.append(batch.window_id.cpu().numpy().astype(np.int64))
        if batch.plan_coverage is not None:
            coverage.append(float(batch.plan_coverage.sum()))
            ahead.append(plan_ahead_s(batch.plan_coverage.reshape(-1).cpu().numpy(), read_s))
            start_speed.append(batch.controls[:, :, 0, 0].reshape(-1).abs().cpu().numpy())
        if batch.history is not None:
            gaps = ~torch.isfinite(batch.history).all(dim=-1).all(dim=-1)  # (B, R): a gap in the robot's past
            partial.append(gaps.reshape(-1).cpu().numpy())
        if progress is not None:
            progress(batch.poses.shape[0])
    if windows == 0:
        raise DataError(f"split {split!r} of dataset {dataset_id} has no windows to evaluate")
    info = info or {}
    results = {
        name: ModelResult(name, accs[name].result(), parameters_of(model), seconds[name], dict(info.get(name, {})))
        for name, model in models.items()
    }
    examples = _examples(candidates, config.examples) if candidates else None
    return EvalResult(
        dataset_id,
        split,
        windows,
        robots,
        horizons,
        results,
        dt_s,
        config.moving_threshold_m,
        dict(aliases or {}),
        examples,
        np.concatenate(window_ids),
        controls="known" if coverage else "logged",
        plan_coverage=sum(coverage) / (windows * robots) if coverage else None,
        plan_ahead_s=np.concatenate(ahead) if ahead and sum(a.size for a in ahead) == windows * robots else None,
        start_speed_mps=np.concatenate(start_speed)
        if start_speed and sum(a.size for a in start_speed) == windows * robots
        else None,
        partial_history=np.concatenate(partial)
        if partial and sum(p.size for p in partial) == windows * robots
        else None,
    )


def _most_moving(batch: WindowBatch, predictions: dict[str, torch.Tensor]):
    """The window of ``batch`` whose robots travel the most: (distance, id, truth, predictions) as numpy."""
    travelled = torch.linalg.vector_norm(torch.diff(batch.poses[..., :2], dim=2), dim=-1).sum(dim=(1, 2))
    i = int(torch.argmax(travelled))
    return (
        float(travelled[i]),
        batch.window_id[i : i + 1].cpu().numpy(),
        batch.poses[i : i + 1].cpu().numpy(),
        {name: p[i : i + 1].detach().cpu().numpy() for name, p in predictions.items()},
    )


def _examples(candidates: list, k: int) -> Examples:
    """The ``k`` most-moving of the per-batch candidates (one per batch, so they are far apart in time)."""
    chosen = sorted(sorted(candidates, key=lambda c: -c[0])[:k], key=lambda c: int(c[1][0]))
    return Examples(
        np.concatenate([c[1] for c in chosen]),
        np.concatenate([c[2] for c in chosen]),
        {name: np.concatenate([c[3][name] for c in chosen]) for name in chosen[0][3]},
    )


def evaluate(
    models: Mapping[str, Any],
    dataset_path: str | Path,
    horizons_s: Iterable[int],
    split: str = "val",
    config: EvalConfig | None = None,
    aliases: Mapping[str, str] | None = None,
    info: Mapping[str, dict[str, Any]] | None = None,
    progress: Callable[[int], None] | None = None,
) -> EvalResult:
    """Evaluate ``models`` (name -> a model with ``forecast(initial_pose, controls, dt_s)``) on ``split`` of the dataset
    at ``dataset_path``.

    Every model sees the same windows in the same order, the same horizons and the same controls;
    each batch is forecast once over the longest horizon and shorter horizons read the prefix.
    Raises :class:`DataError` when a horizon is longer than the dataset's windows.
    """
    from pincode.data.loader import open_dataset

    config = config or EvalConfig()
    dataset = open_dataset(dataset_path)
    window_s = dataset_window_s(dataset)
    horizons = check_horizons(horizons_s, window_s)
    history_s = max((history_needed_s(m) for m in models.values()), default=0)
    extra: dict[str, Any] = {"history_s": history_s} if history_s else {}
    if config.controls != "logged":
        extra["inputs"] = config.controls
    if config.stride > 1:
        batches = _strided(dataset, split, max(horizons), config.batch_size, config.stride, history_s, config.controls)
    else:
        batches = dataset.batches(split, max(horizons), config.batch_size, shuffle=False, **extra)
    result = evaluate_batches(
        models,
        batches,
        horizons,
        dataset_id=dataset.id,
        split=split,
        window_s=window_s,
        config=config,
        aliases=aliases,
        info=info,
        progress=progress,
    )
    days = list(dataset.manifest["splits"].get(split, {}).get("days", []))
    assert result.window_ids is not None  # evaluate_batches always records them
    return with_intervals(
        dataclasses.replace(result, split_days=days), window_start_s(dataset, result.window_ids), config
    )


def window_start_s(dataset: Any, window_ids: np.ndarray) -> np.ndarray | None:
    """``(windows,)`` start times [s since the epoch, UTC] of ``window_ids`` from the dataset's
    ``index.parquet`` (None for a folder without one: no intervals then)."""
    import pyarrow.parquet as pq

    path = Path(dataset.path) / "index.parquet"
    if not path.is_file():
        return None
    table = pq.read_table(path, columns=["window_id", "start_ts"])
    ids = table.column("window_id").to_numpy()
    starts = table.column("start_ts").cast("int64").to_numpy() / 1e6  # timestamp[us] -> s
    order = np.argsort(ids)
    pos = np.searchsorted(ids[order], window_ids)
    if np.any(pos >= ids.shape[0]) or np.any(ids[order][np.minimum(pos, ids.shape[0] - 1)] != window_ids):
        raise DataError(f"dataset {dataset.id}: index.parquet lacks some of the evaluated window ids")
    return starts[order][pos]


def with_intervals(
    result: EvalResult, start_s: np.ndarray | None, config: EvalConfig, reference: str = "unicycle"
) -> EvalResult:
    """``result`` with paired block-bootstrap intervals on every ADE and ratio to ``reference``.

    Blocks are whole days when the windows span at least ``config.interval_min_days`` days, else
    ``config.interval_block_s`` blocks of start time. With one block, or intervals off
    (``interval_draws = 0``), the result is returned unchanged (``uncertainty`` None).
    """
    from pincode.eval.uncertainty import block_labels, bootstrap, compare

    if config.interval_draws == 0 or result.window_ids is None or start_s is None:
        return result
    labels, kind, n_blocks = block_labels(start_s, min_days=config.interval_min_days, block_s=config.interval_block_s)
    if n_blocks < 2:
        return result
    doc: dict[str, Any] = {"models": {}}
    for h in result.horizons_s:  # per horizon: a learned baseline is not scored beyond its training horizon
        errors = {name: result.window_errors(name, h)[:, None] for name, r in result.models.items() if h in r.metrics}
        ref = reference if reference in errors else None
        boot = bootstrap(
            errors, labels, reference=ref, draws=config.interval_draws, level=config.interval_level, seed=0, kind=kind
        ).to_json([h])
        for name, fields in boot.pop("models").items():
            for key, value in fields.items():
                doc["models"].setdefault(name, {}).setdefault(key, {}).update(value)
        doc.update(boot)
    main = result.aliases.get("pincode")
    if main in result.models:  # the chosen model against every other one, paired (e.g. the strongest baseline)
        paired: dict[str, Any] = {}
        for other, res in result.models.items():
            hs = [h for h in result.horizons_s if h in res.metrics and h in result.models[main].metrics]
            if other == main or not hs:
                continue
            a = np.stack([result.window_errors(main, h) for h in hs], axis=1)
            b = np.stack([result.window_errors(other, h) for h in hs], axis=1)
            cmp = compare(a, b, labels, draws=config.interval_draws, level=config.interval_level, seed=0)
            # compare() always has a reference, so every paired field is set
            assert cmp.diff is not None and cmp.diff_ci is not None and cmp.ratio is not None
            assert cmp.ratio_ci is not None and cmp.significant is not None
            paired[other] = {
                "diff_m": {str(h): float(cmp.diff[j]) for j, h in enumerate(hs)},
                "diff_ci_m": {str(h): [float(v) for v in cmp.diff_ci[j]] for j, h in enumerate(hs)},
                "ratio": {str(h): float(cmp.ratio[j]) for j, h in enumerate(hs)},
                "ratio_ci": {str(h): [float(v) for v in cmp.ratio_ci[j]] for j, h in enumerate(hs)},
                "significant": {str(h): bool(cmp.significant[j]) for j, h in enumerate(hs)},
            }
        doc["models"].setdefault(main, {})["paired"] = paired
    return dataclasses.replace(result, uncertainty=doc)


def _strided(
    dataset: Any, split: str, horizon_s: int, batch_size: int, stride: int, history_s: int = 0, inputs: str = "logged"
):
    """Batches of every ``stride``-th window of ``split`` (in index order), with ``history_s`` of history,
    fed ``inputs`` (:data:`pincode.data.loader.INPUTS`)."""
    idx = np.arange(0, dataset.n_windows(split), stride)
    extra: dict[str, Any] = {"history_s": history_s} if history_s else {}
    if inputs != "logged":
        extra["inputs"] = inputs
    for start in range(0, idx.shape[0], batch_size):
        yield dataset.take(split, idx[start : start + batch_size], horizon_s, **extra)


def dataset_window_s(dataset: Any) -> int:
    """The window length [s] of an opened dataset (``Dataset.window_s``, else its manifest)."""
    if isinstance(getattr(dataset, "window_s", None), int):
        return dataset.window_s
    manifest = dataset.manifest
    for where in (manifest.get("config", {}), manifest):
        for key in ("window_s", "window_length_s", "window_seconds"):
            if key in where:
                return int(where[key])
    raise DataError(f"dataset {dataset.id}: manifest names no window length (config.window_s)")

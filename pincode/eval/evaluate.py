"""Evaluate forecasters on a dataset split: the same windows, horizons and controls for every model.

:func:`evaluate` opens a dataset, checks the horizons against its window length, streams the
split's windows once (each batch is forecast by every model over the longest horizon; shorter
horizons read the prefix) and returns an :class:`EvalResult` whose :meth:`~EvalResult.to_json` is
the evaluation JSON of DESIGN §6. :func:`evaluate_batches` is the same over any iterable of
:class:`~pincode.data.batch.WindowBatch` (tests, other sources).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pincode.atomic import write_text_atomic
from pincode.data.batch import WindowBatch
from pincode.errors import DataError
from pincode.eval.config import EvalConfig
from pincode.eval.metrics import HorizonMetrics, MetricAccumulator, horizon_steps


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
                "trajectory_ade_m": {h: m.quantiles() for h, m in per.items()},
                "params": res.params,
                "seconds": res.seconds,
                "info": res.info,
            }
        for alias, target in self.aliases.items():
            if target in models and alias not in models:
                models[alias] = dict(models[target], alias_of=target)
        return {
            "dataset": self.dataset,
            "split": self.split,
            "windows": self.windows,
            "robots": self.robots,
            "trajectories": self.windows * self.robots,
            "horizons_s": list(self.horizons_s),
            "dt_s": self.dt_s,
            "moving_threshold_m": self.moving_threshold_m,
            "models": models,
        }

    def save_json(self, path: str | Path) -> Path:
        """Write :meth:`to_json` to ``path`` atomically."""
        write_text_atomic(path, json.dumps(self.to_json(), indent=2, sort_keys=False) + "\n")
        return Path(path)


def parameters_of(model: Any) -> int | None:
    """Active parameters: a PINCoDE's vector field, a module's trainable parameters, None otherwise."""
    if hasattr(model, "n_parameters") and hasattr(model, "vector_field"):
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
        raise DataError(f"horizon(s) {', '.join(map(str, too_long))} s are longer than the dataset's "
                        f"{window_s} s windows; the longest that can be evaluated is {window_s} s")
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
    candidates: list[tuple[float, np.ndarray, np.ndarray, dict[str, np.ndarray]]] = []
    for batch in batches:
        if window_s is None and not accs:
            horizons = check_horizons(horizons, batch.horizon_s, batch.dt_s)
            longest = max(horizons)
        if not accs:
            dt_s, robots = batch.dt_s, batch.poses.shape[1]
            accs = {name: MetricAccumulator(horizons, dt_s, config.moving_threshold_m) for name in models}
        if config.max_windows and windows >= config.max_windows:
            break
        if config.max_windows:
            keep = config.max_windows - windows
            if batch.poses.shape[0] > keep:
                batch = WindowBatch(batch.poses[:keep], batch.controls[:keep], batch.window_id[:keep], batch.dt_s)
        if batch.horizon_s < longest:
            raise DataError(f"a batch covers {batch.horizon_s} s, shorter than the longest horizon {longest} s")
        batch = batch.prefix(longest).to(config.device)
        predictions = {}
        for name, model in models.items():
            started = time.perf_counter()
            with torch.no_grad():
                pred = model.forecast(batch.initial_pose, batch.controls, batch.dt_s)
            seconds[name] += time.perf_counter() - started
            if tuple(pred.shape) != tuple(batch.poses.shape):
                raise DataError(f"model {name} returned poses {tuple(pred.shape)}, expected {tuple(batch.poses.shape)}")
            if not torch.isfinite(pred).all():
                raise DataError(f"model {name} returned non-finite poses")
            accs[name].update(pred, batch.poses)
            predictions[name] = pred
        if config.examples:
            candidates.append(_most_moving(batch, predictions))
        windows += batch.poses.shape[0]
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
    return EvalResult(dataset_id, split, windows, robots, horizons, results, dt_s, config.moving_threshold_m,
                      dict(aliases or {}), examples)


def _most_moving(batch: WindowBatch, predictions: dict[str, torch.Tensor]):
    """The window of ``batch`` whose robots travel the most: (distance, id, truth, predictions) as numpy."""
    travelled = torch.linalg.vector_norm(torch.diff(batch.poses[..., :2], dim=2), dim=-1).sum(dim=(1, 2))
    i = int(torch.argmax(travelled))
    return (float(travelled[i]), batch.window_id[i : i + 1].cpu().numpy(), batch.poses[i : i + 1].cpu().numpy(),
            {name: p[i : i + 1].detach().cpu().numpy() for name, p in predictions.items()})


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
    """Evaluate ``models`` (name -> ``Forecaster``) on ``split`` of the dataset at ``dataset_path``.

    Every model sees the same windows in the same order, the same horizons and the same controls;
    each batch is forecast once over the longest horizon and shorter horizons read the prefix.
    Raises :class:`DataError` when a horizon is longer than the dataset's windows.
    """
    from pincode.data.loader import open_dataset

    config = config or EvalConfig()
    dataset = open_dataset(dataset_path)
    window_s = dataset_window_s(dataset)
    horizons = check_horizons(horizons_s, window_s)
    if config.stride > 1:
        batches = _strided(dataset, split, max(horizons), config.batch_size, config.stride)
    else:
        batches = dataset.batches(split, max(horizons), config.batch_size, shuffle=False)
    return evaluate_batches(models, batches, horizons, dataset_id=dataset.id, split=split, window_s=window_s,
                            config=config, aliases=aliases, info=info, progress=progress)


def _strided(dataset: Any, split: str, horizon_s: int, batch_size: int, stride: int):
    """Batches of every ``stride``-th window of ``split`` (in index order)."""
    idx = np.arange(0, dataset.n_windows(split), stride)
    for start in range(0, idx.shape[0], batch_size):
        yield dataset.take(split, idx[start : start + batch_size], horizon_s)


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

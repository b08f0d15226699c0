"""Train a learned baseline with the SAME dataset, loss, schedule and loop as PINCoDE.

:func:`train_baseline` builds the baseline sized to the CDE's active parameters (every parameter the
CDE stage of the PINCoDE model the profile's ``[model]`` table describes trains on this dataset: its
vector field and its history encoder; the baseline's count includes its own history encoder), with,
for a ``*_full`` baseline, PINCoDE's inputs (its ``history_s``, encoder widths, online calibration and
learnt correction; the heading features; :mod:`pincode.baselines.inputs`), wraps it in the
training area's :class:`~pincode.train.objectives.ForecastObjective` with the model config's loss
weights (``W_pred, W_uni, W_acc``), and runs :func:`pincode.train.loop.train_loop` on the train
split at ``[train] horizon_s`` with ``[train.cde]``'s learning rate, cosine schedule, epochs, step cap,
batch size, clipping and seed, on the batches PINCoDE reads (``[train] inputs``, and each robot's
history for a baseline with a history encoder, whose calibration prior is the fleet's train-day fit as
PINCoDE's is). With ``[train] inputs = "known"`` the baseline is trained as PINCoDE is: on the logged
odometry with ``[train.cde]``, then fine-tuned on known-at-t0 inputs with ``[train.known]``'s schedule
(PINCoDE's stage ``known_<H>``), so both see the same inputs for the same steps. Output ``OUT/<name>/``:
``checkpoint.pt`` (resumable; ``checkpoint_known.pt`` for the fine-tune), ``metrics.json``, ``model/``
(safetensors artifact).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import torch

from pincode.baselines.artifact import save_baseline
from pincode.baselines.config import BaselineConfig
from pincode.baselines.registry import LEARNED, build_learned
from pincode.baselines.sizing import count_parameters, match_width
from pincode.baselines.spec import NetSpec, architecture_of
from pincode.core.atomic import write_text_atomic
from pincode.core.config import as_dict
from pincode.core.errors import ConfigError, DataError
from pincode.core.folder_lock import one_writer
from pincode.core.stats import NormStats
from pincode.train.host_memory import keep_freed_memory

MODEL = "model"
CHECKPOINT = "checkpoint.pt"
KNOWN_CHECKPOINT = "checkpoint_known.pt"
METRICS = "metrics.json"


@dataclass(frozen=True)
class BaselineTraining:
    """Everything :func:`train_baseline` needs: the PINCoDE configs it mirrors and the baseline architecture."""

    model: Any = None
    """The ``[model]`` config (``ModelConfig``): loss weights and the CDE whose parameters are matched."""
    train: Any = None
    """The ``[train]`` config (``TrainConfig``): the same schedule, batch size and horizon as PINCoDE."""
    learned: BaselineConfig = field(default_factory=BaselineConfig)
    """How the learned baselines are built (``[evaluate.learned]``)."""


def cde_active_parameters(model_config: Any, robots: int, stats: Any) -> int:
    """Parameters the CDE stage trains of the PINCoDE model ``model_config`` describes: all but the frozen
    autoencoder (the vector field and the history encoder; ``PINCoDE.n_parameters("active")``)."""
    from pincode.model.pincode_model import PINCoDE

    config = dataclasses.replace(model_config, n_robots=robots) if model_config.n_robots != robots else model_config
    with torch.device("meta"):
        return PINCoDE(config, stats).n_parameters("active")


def full_inputs(model_config: Any) -> dict[str, Any]:
    """The :class:`NetSpec` fields of a ``*_full`` baseline that follow PINCoDE's inputs: the history fields
    (none when it reads no history), the idle flag (with PINCoDE's ``idle_channel``) and the plan context
    (with PINCoDE's ``plan_context``)."""
    if model_config is None:
        return {}
    inputs: dict[str, Any] = {"idle": True} if model_config.uses_idle_channel else {}
    if model_config.uses_plan_context:
        inputs["plan_context"] = True
    if not model_config.uses_history:
        return inputs
    return {
        "history_s": model_config.history_s,
        "history_hidden": model_config.history_hidden,
        "history_features": model_config.history_features,
        "history_calibration": model_config.history_calibration,
        "history_correction": model_config.history_correction,
        **inputs,
    }


def baseline_spec(
    name: str, learned: BaselineConfig, robots: int, scales: NormStats, target: int, model_config: Any = None
) -> NetSpec:
    """The spec of baseline ``name`` sized to ``target`` parameters (``learned.width`` when target is 0);
    a ``*_full`` one reads the history as ``model_config`` (PINCoDE's ``ModelConfig``) does."""
    if name not in LEARNED:
        raise ConfigError(f"train_baseline: {name!r} is not a learned baseline; choose one of {', '.join(LEARNED)}")
    arch = architecture_of(name)
    spec = NetSpec(
        name=name,
        width=max(learned.width, learned.heads) // learned.heads * learned.heads
        if arch == "transformer"
        else learned.width,
        layers=learned.tcn_layers if arch == "tcn" else learned.layers,
        layout=learned.layout,
        residual=learned.residual,
        robots=robots if learned.layout == "joint" else 0,
        kernel_size=learned.kernel_size,
        heads=learned.heads,
        scales=scales,
        **(full_inputs(model_config) if name.endswith("_full") else {}),
    )
    return match_width(spec, target, learned.param_tolerance) if target > 0 else spec


def train_baseline(
    name: str,
    dataset_path: str | Path,
    config: BaselineTraining,
    out_dir: str | Path,
    logger: Any = None,
    resume: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Train baseline ``name`` on the dataset's train split; returns the ``metrics.json`` content.

    ``metrics.json``: ``{"name", "folder", "artifact", "params", "target_params", "width", "history_s",
    "steps", "metrics" (last validation), "windows_per_s", "seconds"}``. Raises :class:`PincodeError`
    when another process is training ``OUT/<name>``.
    """
    with one_writer(out_dir, name, f"train baseline {name}"):
        return _train_baseline_locked(name, dataset_path, config, out_dir, logger, resume, progress)


def _train_baseline_locked(
    name: str,
    dataset_path: str | Path,
    config: BaselineTraining,
    out_dir: str | Path,
    logger: Any,
    resume: bool,
    progress: bool,
) -> dict[str, Any]:
    from pincode.core.progress import Progress
    from pincode.data.loader import open_dataset
    from pincode.model.history import reads_plan_context
    from pincode.model.losses import weights_of
    from pincode.train.config import LoopSettings
    from pincode.train.data import DatasetSource
    from pincode.train.frame import training_stats
    from pincode.train.logger import NullLogger, PrefixLogger
    from pincode.train.loop import total_steps, train_loop
    from pincode.train.metrics import ade_by_horizon
    from pincode.train.objectives import ForecastObjective
    from pincode.train.stages import validation_batches

    if config.model is None or config.train is None:
        raise ConfigError("train_baseline: config needs the [model] and [train] configs (Settings.baseline_training)")
    tc, mc, learned = config.train, config.model, config.learned
    folder = Path(out_dir) / name
    if resume and (folder / METRICS).is_file() and (folder / MODEL).is_dir():
        return json.loads((folder / METRICS).read_text(encoding="utf-8"))
    if not resume and folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    torch.set_num_threads(tc.threads)
    if tc.keep_freed_memory:
        keep_freed_memory()
    dataset = open_dataset(dataset_path)
    if tc.horizon_s > dataset.window_s:
        raise DataError(
            f"train_baseline {name}: horizon {tc.horizon_s} s is longer than the dataset's {dataset.window_s} s windows"
        )
    st = training_stats(dataset)  # phi estimated here for a dataset built before it existed
    scales = NormStats.coerce(st)
    target = learned.target_params or cde_active_parameters(mc, dataset.top_n, st)
    torch.manual_seed(tc.seed)
    spec = baseline_spec(name, learned, dataset.top_n, scales, target, mc)
    model = build_learned(spec)
    encoder = model.inputs.history_encoder
    if encoder is not None and encoder.calibrate:
        from pincode.data.calibration import load_or_fit_calibration

        encoder.set_prior(*load_or_fit_calibration(dataset).fleet.as_tuple())  # as PINCoDE's CDE stage does
    objective = ForecastObjective(model, weights_of(mc))
    horizons = sorted({h for h in (5, 10, 60) if h <= tc.horizon_s} | {tc.horizon_s})

    def evaluate(obj: torch.nn.Module) -> dict[str, float]:  # train_loop passes it `objective`
        # PINCoDE's subset (not the first windows: the idle night), with the history the model reads
        val = validation_batches(dataset, tc.horizon_s, tc, model.history_s)
        forecast = cast(ForecastObjective, obj).model.forecast
        plans = reads_plan_context(model)
        return {f"ade_m@{h}": v for h, v in ade_by_horizon(forecast, val, horizons, plans).items()}

    log = PrefixLogger(logger or NullLogger(), f"baseline_{name}/")
    log.log_params({"baseline": spec.to_dict(), "train": as_dict(tc), "target_params": target})
    # (inputs, schedule, checkpoint, logger, label): known inputs pretrain on logged first, as PINCoDE does
    phases = [("logged" if tc.inputs == "known" else tc.inputs, tc.cde, CHECKPOINT, log, f"train {name}")]
    if tc.inputs == "known":
        phases.append(("known", tc.known, KNOWN_CHECKPOINT, PrefixLogger(log, "known/"), f"train {name} known"))
    done = 0
    for inputs, schedule, checkpoint, phase_log, label in phases:
        if inputs == "known" and not tc.calibrate_references:
            _read_references_uncalibrated(model)
        source = DatasetSource(
            dataset, "train", tc.horizon_s, schedule.batch_size, seed=tc.seed, history_s=model.history_s, inputs=inputs
        )
        settings = LoopSettings.from_schedule(schedule, tc)
        steps = total_steps(settings, source)
        result = train_loop(
            objective,
            source,
            settings,
            checkpoint_path=folder / checkpoint,
            logger=phase_log,
            evaluate=evaluate if dataset.n_windows("val") else None,
            resume=resume,
            progress=Progress(label, total=steps, unit="steps", interval_s=10.0) if progress else None,
        )
        done += result.steps
    model.eval()
    params = count_parameters(model)
    summary = {
        "name": name,
        "folder": str(folder),
        "artifact": str(folder / MODEL),
        "params": params,
        "target_params": target,
        "width": spec.width,
        "history_s": model.history_s,
        "steps": done,
        "metrics": result.last_eval,
        "windows_per_s": result.windows_per_s,
        "seconds": time.monotonic() - started,
    }
    save_baseline(
        model,
        folder / MODEL,
        trained={
            "dataset": dataset.id,
            "horizon_s": tc.horizon_s,
            "steps": done,
            "target_params": target,
            "metrics": result.last_eval,
            "train": as_dict(tc),
        },
    )
    write_text_atomic(folder / METRICS, json.dumps(summary, indent=2, sort_keys=True) + "\n")
    return summary


def _read_references_uncalibrated(model: Any) -> None:
    """Let ``model``'s online odometry fit inform its context only (``[train] calibrate_references = false``):
    its known phase reads plan references, which are not odometry (as PINCoDE's known stage)."""
    encoder = model.inputs.history_encoder
    if encoder is not None and encoder.calibrate:
        encoder.calibrate_controls = False
        model.spec = dataclasses.replace(model.spec, calibrate_controls=False)


def train_baselines(
    names: list[str],
    dataset_path: str | Path,
    config: BaselineTraining,
    out_dir: str | Path,
    workers: int = 0,
    progress: bool = False,
) -> Iterator[dict[str, Any]]:
    """:func:`train_baseline` for each of ``names``, ``workers`` at a time in their own processes (0: one per
    usable core, :func:`pincode.train.side_by_side.trainings_at_once`; 1: here, one after the other); yields
    each summary in the order of ``names``. Side by side, each training's threads are cut to share the cores."""
    from pincode.train.side_by_side import side_by_side, threads_each, trainings_at_once

    if config.train is None:
        raise ConfigError("train_baselines: config needs the [train] config (Settings.baseline_training)")
    at_once = trainings_at_once(len(names), workers)
    threads = threads_each(at_once, config.train.threads)
    each = dataclasses.replace(config, train=dataclasses.replace(config.train, threads=threads))
    jobs = [(name, str(dataset_path), each, str(out_dir)) for name in names]
    yield from side_by_side(train_baseline, jobs, at_once, progress=progress)

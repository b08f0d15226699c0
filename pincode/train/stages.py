"""The training stages as library functions: autoencoder, CDE at 60 s, curriculum 120 -> 180 -> 240 s.

Each stage reads a dataset folder, writes into its own folder under ``out_dir`` and returns a
:class:`StageResult`::

    OUT/
      ae/             checkpoint.pt, metrics.json, model/ (artifact: the trained autoencoder)
      cde_60/         checkpoint.pt, metrics.json, model/
      curriculum_120/ ... curriculum_180/ ... curriculum_240/ ...
      model/          the latest trained forecaster (artifact), replaced after each CDE stage

``train_cde`` needs ``OUT/ae/model`` and freezes the autoencoder; the first curriculum stage starts
from ``OUT/cde_60/model`` and each further one from the previous. ``resume=True`` continues a
stage from its checkpoint and skips a stage whose ``metrics.json`` is already written.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from pincode.core.atomic import write_text_atomic
from pincode.core.config import as_dict
from pincode.core.errors import DataError
from pincode.core.folder_lock import one_writer
from pincode.core.progress import Progress
from pincode.model.artifact import load_artifact, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.history import history_kwargs, history_needed_s, reads_plan_context
from pincode.model.losses import weights_of
from pincode.model.pincode_model import PINCoDE
from pincode.train.config import LoopSettings, Schedule, TrainConfig
from pincode.train.data import DatasetSource
from pincode.train.distributed import DistInfo, barrier, init_distributed
from pincode.train.frame import training_stats
from pincode.train.host_memory import keep_freed_memory
from pincode.train.logger import Logger, NullLogger, PrefixLogger
from pincode.train.loop import train_loop
from pincode.train.metrics import DEFAULT_HORIZONS_S, ade_by_horizon, limited, unicycle_forecast
from pincode.train.objectives import AutoencoderObjective, ForecastObjective
from pincode.train.precision import require_native_precision
from pincode.train.stage_config import StageConfig

CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.json"
MODEL = "model"


@dataclass
class StageResult:
    """What a stage produced."""

    stage: str
    """``"ae"``, ``"cde_60"``, ``"curriculum_240"``, ...; for ``train_curriculum`` the last stage."""
    folder: Path
    """The stage's folder (checkpoint, metrics.json, model/)."""
    artifact: Path
    """The model artifact the stage wrote."""
    steps: int
    """Optimisation steps of the stage."""
    metrics: dict[str, float]
    """Final validation metrics (``recon_m``; ``ade_m@H``, ``unicycle_ade_m@H``, loss terms)."""
    windows_per_s: float
    """Training throughput of this session [windows/s]."""
    seconds: float
    """Wall time of the stage in this session [s]."""
    stopped_early: bool = False
    """The stage met its target before its budget (autoencoder)."""
    stages: list["StageResult"] = field(default_factory=list)
    """``train_curriculum``: the result of each curriculum stage."""

    @classmethod
    def of_worker(
        cls, stage: str, folder: Path, result: Any, started: float, stopped_early: bool = False
    ) -> "StageResult":
        """What a DDP worker other than rank 0 returns: the loop's counts, nothing saved (rank 0 writes the
        artifact); ``result`` is the :class:`~pincode.train.loop.LoopResult`, ``started`` a ``time.monotonic()``."""
        return cls(
            stage,
            folder,
            folder / MODEL,
            result.steps,
            result.last_eval,
            result.windows_per_s,
            time.monotonic() - started,
            stopped_early,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (what ``metrics.json`` and ``pincode train --json`` hold)."""
        return {
            "stage": self.stage,
            "folder": str(self.folder),
            "artifact": str(self.artifact),
            "steps": self.steps,
            "metrics": self.metrics,
            "windows_per_s": self.windows_per_s,
            "seconds": self.seconds,
            "stopped_early": self.stopped_early,
            "stages": [s.to_dict() for s in self.stages],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "StageResult":
        """Inverse of :meth:`to_dict`."""
        return cls(
            data["stage"],
            Path(data["folder"]),
            Path(data["artifact"]),
            int(data["steps"]),
            dict(data["metrics"]),
            float(data["windows_per_s"]),
            float(data["seconds"]),
            bool(data["stopped_early"]),
            [cls.from_dict(s) for s in data.get("stages", [])],
        )


def _open(dataset_path: str | Path):
    from pincode.data.loader import open_dataset  # dataset area; opened per stage

    return open_dataset(dataset_path)


MAX_PLAUSIBLE_V_STD = 10.0
"""A robot fleet whose speeds spread by more than this [m/s] is a data defect, not a fleet."""


def _check_stats(dataset) -> None:
    """Refuse to train on a dataset whose train statistics are physically implausible."""
    stats = dataset.stats
    if not stats.v_std < MAX_PLAUSIBLE_V_STD:
        raise DataError(
            f"dataset {getattr(dataset, 'id', '?')}: train v_std = {stats.v_std:.4g} m/s is not a robot "
            f"fleet's (limit {MAX_PLAUSIBLE_V_STD} m/s; pos_std = {stats.pos_std:.4g} m): the series holds "
            "non-physical rows (check the resampling); refusing to train on it"
        )


def _fit_model_config(config: ModelConfig, dataset) -> ModelConfig:
    """The model config with ``n_robots`` set to the dataset's robots per window."""
    n = int(getattr(dataset, "top_n", config.n_robots))
    return config if n == config.n_robots else dataclasses.replace(config, n_robots=n)


def _check_horizon(dataset, horizon_s: int, what: str) -> None:
    window = int(getattr(dataset, "window_s", horizon_s))
    if horizon_s > window:
        raise DataError(f"{what}: horizon {horizon_s} s is longer than the dataset's {window} s windows")


VAL_SEED = 20240917
"""Seed of the fixed random subset of validation windows scored during training (the first windows
of a split are the night's idle fleet, not a fair sample)."""


def validation_batches(dataset, horizon_s: int, config: TrainConfig, history_s: int = 0):
    """The trainer's validation subset: ``config.eval_windows`` val windows drawn with :data:`VAL_SEED` (all of
    them when there are fewer), in batches of ``config.cde.batch_size``; the same windows for every stage and
    every learned baseline, so their logged validation ADEs compare."""
    shuffle = bool(config.eval_windows) and config.eval_windows < dataset.n_windows("val")
    extra: dict[str, Any] = {"history_s": history_s} if history_s else {}
    if config.inputs != "logged":
        extra["inputs"] = config.inputs
    return limited(
        dataset.batches("val", horizon_s, config.cde.batch_size, shuffle=shuffle, seed=VAL_SEED, **extra),
        config.eval_windows,
    )


def _forecast_evaluator(dataset, horizon_s: int, config: TrainConfig):
    """Validation ADE per horizon (and the unicycle's, computed once) plus mean loss terms."""
    # every stage reports the selection horizon, so pincode.train.selection can compare them
    wanted = {h for h in DEFAULT_HORIZONS_S if h <= horizon_s} | {horizon_s, min(config.selection_horizon_s, horizon_s)}
    horizons = sorted(wanted)
    if dataset.n_windows("val") == 0:
        return None
    try:
        reference = ade_by_horizon(unicycle_forecast, validation_batches(dataset, horizon_s, config), horizons)
    except ImportError:
        reference = {}

    def evaluate(objective: ForecastObjective) -> dict[str, float]:
        model = objective.model
        history_s = history_needed_s(model)
        plans = reads_plan_context(model)
        out = {
            f"ade_m@{h}": v
            for h, v in ade_by_horizon(
                model.forecast, validation_batches(dataset, horizon_s, config, history_s), horizons, plans
            ).items()
        }
        out.update({f"unicycle_ade_m@{h}": v for h, v in reference.items()})
        sums: dict[str, float] = {}
        n = 0
        for batch in validation_batches(dataset, horizon_s, config, history_s):
            for k, v in objective(batch.poses, batch.controls, batch.dt_s, **history_kwargs(batch, plans)).items():
                sums[k] = sums.get(k, 0.0) + float(v.detach()) * batch.poses.shape[0]
            n += batch.poses.shape[0]
        out.update({k: v / max(n, 1) for k, v in sums.items()})
        return out

    return evaluate


def _autoencoder_evaluator(dataset, horizon_s: int, config: TrainConfig):
    if dataset.n_windows("val") == 0:
        return None

    def evaluate(objective: AutoencoderObjective) -> dict[str, float]:
        sums, n = {"loss": 0.0, "recon_m": 0.0}, 0
        for batch in validation_batches(dataset, horizon_s, dataclasses.replace(config, inputs="logged")):
            terms = objective(batch.poses, batch.controls, batch.dt_s)
            for k in sums:
                sums[k] += float(terms[k]) * batch.poses.shape[0]
            n += batch.poses.shape[0]
        return {k: v / max(n, 1) for k, v in sums.items()}

    return evaluate


def finish_on_every_rank(
    info: DistInfo,
    stage: str,
    folder: Path,
    model: PINCoDE,
    loop_result,
    started: float,
    dataset,
    config: StageConfig,
    extra_artifact: Path | None = None,
) -> StageResult:
    """The stage's result on every process: rank 0 writes the artifact (and ``extra_artifact``) and
    ``metrics.json``, then every rank waits for it, since the next stage (the curriculum's next
    horizon) reads that artifact on every rank; the other ranks return the loop's counts."""
    if not info.is_main:
        barrier(info)
        return StageResult.of_worker(stage, folder, loop_result, started, loop_result.stopped_early)
    reading = _plan_reading(dataset)
    artifact = save_artifact(
        model,
        folder / MODEL,
        extra={
            "stage": stage,
            "dataset": getattr(dataset, "id", ""),
            "metrics": loop_result.last_eval,
            "train": as_dict(config.train),
            **reading,
        },
    )
    if extra_artifact is not None:
        save_artifact(
            model,
            extra_artifact,
            extra={"stage": stage, "dataset": getattr(dataset, "id", ""), "metrics": loop_result.last_eval, **reading},
        )
    result = StageResult(
        stage,
        folder,
        artifact,
        loop_result.steps,
        loop_result.last_eval,
        loop_result.windows_per_s,
        time.monotonic() - started,
        loop_result.stopped_early,
    )
    write_text_atomic(folder / METRICS, json.dumps(result.to_dict(), indent=2, sort_keys=True) + "\n")
    barrier(info)
    return result


def _plan_reading(dataset) -> dict[str, Any]:
    """``{"plan_reading": {...}}``: how the dataset's plans are read (fitted on its train days), stored
    with the model so that a live forecast reads plans as training did; empty without plans."""
    if not getattr(dataset, "has_plans", False):
        return {}
    return {"plan_reading": dataclasses.asdict(dataset.plan_reading)}


def _done(folder: Path, resume: bool) -> StageResult | None:
    path = folder / METRICS
    if resume and path.is_file() and (folder / MODEL).is_dir():
        return StageResult.from_dict(json.loads(path.read_text(encoding="utf-8")))
    return None


def _fresh(folder: Path, resume: bool, info: DistInfo) -> None:
    """Without resume a stage starts from scratch: its old folder is removed (by rank 0)."""
    if info.is_main:
        if not resume and folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True, exist_ok=True)
    barrier(info)


def _setup(config: StageConfig, logger: Logger | None, stage: str, info: DistInfo) -> Logger:
    require_native_precision(config.train.precision, info.device)
    torch.set_num_threads(config.train.threads)
    if config.train.keep_freed_memory:
        keep_freed_memory()
    inner = logger if (logger is not None and info.is_main) else NullLogger()
    log = PrefixLogger(inner, f"{stage}/")
    log.log_params({"model": as_dict(config.model), "train": as_dict(config.train)})
    return log


def _progress(label: str, steps: int, show: bool) -> Progress | None:
    return Progress(label, total=steps, unit="steps", interval_s=10.0) if show else None


def train_autoencoder(
    dataset_path: str | Path,
    config: StageConfig,
    out_dir: str | Path,
    logger: Logger | None = None,
    resume: bool = False,
    progress: bool = False,
) -> StageResult:
    """Train the pose autoencoder until its mean validation reconstruction error is below
    ``train.ae_target_m`` or its budget (``train.autoencoder``: ``epochs`` / ``max_steps``) is spent.

    Writes ``OUT/ae/`` and returns its :class:`StageResult` (``metrics["recon_m"]`` [m]). Raises
    :class:`PincodeError` when another process is training the same folder.
    """
    info = init_distributed()
    with one_writer(out_dir, "ae", "train ae", enabled=info.is_main):
        return _autoencoder_stage(dataset_path, config, Path(out_dir), logger, resume, progress, info)


def _autoencoder_stage(
    dataset_path, config: StageConfig, out_dir: Path, logger, resume: bool, progress: bool, info: DistInfo
) -> StageResult:
    stage, folder = "ae", out_dir / "ae"
    if (done := _done(folder, resume)) is not None:
        return done
    _fresh(folder, resume, info)
    started = time.monotonic()
    log = _setup(config, logger, stage, info)
    dataset = _open(dataset_path)
    _check_stats(dataset)
    tc = config.train
    horizon = min(tc.ae_horizon_s, int(getattr(dataset, "window_s", tc.ae_horizon_s)))
    torch.manual_seed(tc.seed)
    model = PINCoDE(_fit_model_config(config.model, dataset), training_stats(dataset))
    for p in model.vector_field.parameters():
        p.requires_grad_(False)
    objective = AutoencoderObjective(model)
    source = DatasetSource(dataset, "train", horizon, tc.autoencoder.batch_size, seed=tc.seed)
    settings = LoopSettings.from_schedule(tc.autoencoder, tc)
    evaluate = _autoencoder_evaluator(dataset, horizon, tc)
    from pincode.train.loop import total_steps

    result = train_loop(
        objective,
        source,
        settings,
        checkpoint_path=folder / CHECKPOINT,
        logger=log,
        evaluate=evaluate,
        stop_when=lambda m: m.get("recon_m", float("inf")) < tc.ae_target_m,
        resume=resume,
        progress=_progress("train ae", total_steps(settings, source), info.is_main and progress),
        dist_info=info,
    )
    return finish_on_every_rank(info, stage, folder, model, result, started, dataset, config)


@dataclass(frozen=True)
class ForecastStage:
    """One forecasting stage of a run: where it starts from, its horizon and its schedule."""

    name: str
    """``"cde_60"``, ``"curriculum_120"``, ...: its folder under the training folder."""
    init: Path
    """The model artifact it starts from (``OUT/ae/model`` for the CDE stage)."""
    horizon_s: int
    """Training horizon [s]."""
    schedule: Schedule
    """Rates, budget and batch (``train.cde`` or ``train.curriculum``)."""
    from_autoencoder: bool
    """Take only the autoencoder from ``init`` (the CDE stage) rather than the whole model."""
    inputs: str = "logged"
    """The inputs it trains and validates on (``pincode.data.loader.INPUTS``)."""


def _forecast_stage(
    spec: ForecastStage, dataset_path, config: StageConfig, out_dir: Path, logger, resume: bool, progress: bool
) -> StageResult:
    info = init_distributed()
    with one_writer(out_dir, spec.name, f"train {spec.name}", enabled=info.is_main):
        return _forecast_stage_locked(spec, dataset_path, config, out_dir, logger, resume, progress, info)


def _forecast_stage_locked(
    spec: ForecastStage,
    dataset_path,
    config: StageConfig,
    out_dir: Path,
    logger,
    resume: bool,
    progress: bool,
    info: DistInfo,
) -> StageResult:
    stage, init, horizon_s, from_autoencoder = spec.name, spec.init, spec.horizon_s, spec.from_autoencoder
    config = dataclasses.replace(config, train=dataclasses.replace(config.train, inputs=spec.inputs))
    folder = out_dir / stage
    if (done := _done(folder, resume)) is not None:
        return done
    if not (init / "config.json").is_file():
        need = "run `pincode train ae` first" if from_autoencoder else "train the previous stage first"
        raise DataError(f"{stage}: no model at {init} ({need})")
    _fresh(folder, resume, info)
    started = time.monotonic()
    log = _setup(config, logger, stage, info)
    dataset = _open(dataset_path)
    _check_stats(dataset)
    _check_horizon(dataset, horizon_s, stage)
    tc = config.train
    previous = load_artifact(init)
    torch.manual_seed(tc.seed)
    # the site orientation is the one the model it starts from was trained in (the joint
    # autoencoder reads poses in that frame); the ae stage estimated it (pincode.train.frame)
    stats = dataclasses.replace(dataset.stats, phi=previous.stats.phi)
    model_config = _fit_model_config(config.model, dataset)
    if spec.inputs == "known":
        # the references of plans are not odometry: the profile says whether the odometry fit applies to them
        model_config = dataclasses.replace(model_config, calibrate_controls=tc.calibrate_references)
    model = PINCoDE(model_config, stats)
    try:
        if from_autoencoder:
            model.autoencoder.load_state_dict(previous.autoencoder.state_dict())
        else:
            model.load_state_dict(previous.state_dict())
    except RuntimeError as exc:
        raise DataError(f"{stage}: the model at {init} does not fit the profile's [model] config: {exc}") from exc
    if from_autoencoder and model.history_encoder is not None and model.history_encoder.calibrate:
        from pincode.data.calibration import load_or_fit_calibration

        # the online calibration shrinks toward the fleet's train-day fit; later stages inherit it
        model.history_encoder.set_prior(*load_or_fit_calibration(dataset).fleet.as_tuple())
    model.freeze_autoencoder()
    model.train()
    objective = ForecastObjective(model, weights_of(model.config))
    source = DatasetSource(
        dataset,
        "train",
        horizon_s,
        spec.schedule.batch_size,
        seed=tc.seed,
        history_s=model.history_s,
        inputs=tc.inputs,
    )
    settings = LoopSettings.from_schedule(spec.schedule, tc)
    from pincode.train.loop import total_steps

    result = train_loop(
        objective,
        source,
        settings,
        checkpoint_path=folder / CHECKPOINT,
        logger=log,
        evaluate=_forecast_evaluator(dataset, horizon_s, tc),
        resume=resume,
        progress=_progress(f"train {stage}", total_steps(settings, source), info.is_main and progress),
        dist_info=info,
    )
    return finish_on_every_rank(
        info, stage, folder, model, result, started, dataset, config, extra_artifact=out_dir / MODEL
    )


def train_cde(
    dataset_path: str | Path,
    config: StageConfig,
    out_dir: str | Path,
    logger: Logger | None = None,
    resume: bool = False,
    progress: bool = False,
) -> StageResult:
    """Train the latent CDE at ``train.horizon_s`` (60 s) on the frozen autoencoder of ``OUT/ae``.

    Writes ``OUT/cde_<H>/`` and ``OUT/model``; ``metrics`` hold validation ``ade_m@h`` beside
    ``unicycle_ade_m@h`` for h in 5, 10, 60 s and the loss terms.
    """
    out_dir, tc = Path(out_dir), config.train
    spec = ForecastStage(f"cde_{tc.horizon_s}", out_dir / "ae" / MODEL, tc.horizon_s, tc.cde, from_autoencoder=True)
    return _forecast_stage(spec, dataset_path, config, out_dir, logger, resume, progress)


def known_stage_name(config: StageConfig) -> str | None:
    """``known_<H>`` when the profile trains for known inputs (``[train] inputs = "known"``), else None."""
    return f"known_{config.train.horizon_s}" if config.train.inputs == "known" else None


def train_known(
    dataset_path: str | Path,
    config: StageConfig,
    out_dir: str | Path,
    logger: Logger | None = None,
    resume: bool = False,
    progress: bool = False,
) -> StageResult:
    """Fine-tune ``OUT/cde_<H>`` (trained on the logged odometry) at ``horizon_s`` on known-at-t0 inputs
    (``[train.known]``): the paper's deployment advice, a model for the references a live forecast has.

    Writes ``OUT/known_<H>/`` and ``OUT/model``. Raises :class:`DataError` when the profile does not train
    for known inputs or the CDE stage is missing.
    """
    out_dir, tc = Path(out_dir), config.train
    name = known_stage_name(config)
    if name is None:
        raise DataError('train known: the profile trains for logged inputs ([train] inputs = "known" to use it)')
    spec = ForecastStage(
        name, out_dir / f"cde_{tc.horizon_s}" / MODEL, tc.horizon_s, tc.known, from_autoencoder=False, inputs="known"
    )
    return _forecast_stage(spec, dataset_path, config, out_dir, logger, resume, progress)


def train_curriculum(
    dataset_path: str | Path,
    config: StageConfig,
    out_dir: str | Path,
    logger: Logger | None = None,
    resume: bool = False,
    progress: bool = False,
) -> StageResult:
    """Fine-tune the CDE stage by stage over ``train.curriculum_horizons_s`` (120 -> 180 -> 240 s).

    Each stage starts from the previous one's model (the first from ``OUT/cde_<H>``, or ``OUT/known_<H>``
    when the profile trains for known inputs, on which the stages then train), has its own
    folder, checkpoint and metrics; returns the last stage's result with every stage in ``stages``.
    """
    out_dir, tc = Path(out_dir), config.train
    init = out_dir / (known_stage_name(config) or f"cde_{tc.horizon_s}") / MODEL
    results: list[StageResult] = []
    for horizon in tc.curriculum_horizons_s:
        stage = f"curriculum_{horizon}"
        spec = ForecastStage(stage, init, horizon, tc.curriculum, from_autoencoder=False, inputs=tc.inputs)
        result = _forecast_stage(spec, dataset_path, config, out_dir, logger, resume, progress)
        results.append(result)
        init = out_dir / stage / MODEL
    last = results[-1]
    return dataclasses.replace(last, stages=results)

"""Train the ablations of paper Table II beside a finished run, with its data, budget and schedule.

:func:`train_ablations` takes a training folder ``RUN`` (with ``RUN/ae/model``, the run's frozen
autoencoder) and trains, for each ablation of :func:`pincode.model.ablations.applicable_ablations`,
the CDE stage at ``[train] horizon_s`` (and, for a run trained for known inputs, its ``known_<H>``
fine-tune) with the run's ``[train]`` config unchanged (same windows,
seed, batch size, learning rate, steps) and the model config changed only by
:func:`~pincode.model.ablations.ablate`. The autoencoder is the run's own (copied, not retrained:
no ablation touches it), so the ablated CDE is the only difference::

    RUN/ablations/<ablation>/ae/       copy of RUN/ae
    RUN/ablations/<ablation>/cde_60/   checkpoint.pt, metrics.json, model/ (named by the ablation)
    RUN/ablations/<ablation>/known_60/ the same, fine-tuned on known inputs ([train] inputs = "known")
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from pincode.core.errors import DataError
from pincode.model.ablations import ablate, applicable_ablations
from pincode.train.logger import Logger
from pincode.train.side_by_side import side_by_side, threads_each, trainings_at_once
from pincode.train.stage_config import StageConfig
from pincode.train.stages import MODEL, StageResult, known_stage_name, train_cde, train_known

FOLDER = "ablations"


def train_ablations(
    dataset_path: str | Path,
    config: StageConfig,
    run_dir: str | Path,
    ablations: tuple[str, ...] | None = None,
    logger: Logger | None = None,
    resume: bool = False,
    progress: bool = False,
    workers: int = 1,
) -> dict[str, StageResult]:
    """Ablation name -> the result of its last stage (CDE, or its known fine-tune), under ``run_dir/ablations/<name>``.

    ``ablations`` None trains every ablation that changes ``config.model``. ``workers`` ablations train at
    once in their own processes (0: one per usable core, :func:`pincode.train.side_by_side.trainings_at_once`;
    1: here, one after the other).

    Raises:
        DataError: ``run_dir`` has no trained autoencoder (``run_dir/ae/model``).
    """
    run_dir = Path(run_dir)
    ae = run_dir / "ae"
    if not (ae / MODEL / "config.json").is_file():
        raise DataError(f"ablations: no autoencoder at {ae / MODEL} (train the run first: `pincode train ae`)")
    names = applicable_ablations(config.model) if ablations is None else ablations
    # a logger lives in this process (an MLflow run): with one, the ablations train here, one after the other
    at_once = 1 if logger is not None else trainings_at_once(len(names), workers)
    threads = threads_each(at_once, config.train.threads)
    each = dataclasses.replace(config, train=dataclasses.replace(config.train, threads=threads))
    jobs = [(str(dataset_path), each, str(run_dir), name) for name in names]
    results = side_by_side(train_ablation, jobs, at_once, logger=logger, resume=resume, progress=progress)
    return dict(zip(names, results))


def train_ablation(
    dataset_path: str | Path,
    config: StageConfig,
    run_dir: str | Path,
    name: str,
    logger: Logger | None = None,
    resume: bool = False,
    progress: bool = False,
) -> StageResult:
    """Ablation ``name`` of ``config.model`` trained under ``run_dir/ablations/<name>`` (its CDE stage, then its
    ``known_<H>`` fine-tune for a run trained for known inputs); returns the last stage's result."""
    ae = Path(run_dir) / "ae"
    out = Path(run_dir) / FOLDER / name
    if not resume and out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    if not (out / "ae" / MODEL / "config.json").is_file():
        shutil.copytree(ae, out / "ae", dirs_exist_ok=True)
    ablated = dataclasses.replace(config, model=ablate(config.model, name))
    result = train_cde(dataset_path, ablated, out, logger=logger, resume=resume, progress=progress)
    if known_stage_name(ablated) is not None:  # trained for known inputs: fine-tuned as the full model is
        result = train_known(dataset_path, ablated, out, logger=logger, resume=resume, progress=progress)
    return result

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

from pincode.errors import DataError
from pincode.model.ablations import ablate, applicable_ablations
from pincode.train.logger import Logger
from pincode.train.stages import MODEL, StageConfig, StageResult, known_stage_name, train_cde, train_known

FOLDER = "ablations"


def train_ablations(
    dataset_path: str | Path,
    config: StageConfig,
    run_dir: str | Path,
    ablations: tuple[str, ...] | None = None,
    logger: Logger | None = None,
    resume: bool = False,
    progress: bool = False,
) -> dict[str, StageResult]:
    """Ablation name -> the result of its CDE stage, trained under ``run_dir/ablations/<name>``.

    ``ablations`` None trains every ablation that changes ``config.model``.

    Raises:
        DataError: ``run_dir`` has no trained autoencoder (``run_dir/ae/model``).
    """
    run_dir = Path(run_dir)
    ae = run_dir / "ae"
    if not (ae / MODEL / "config.json").is_file():
        raise DataError(f"ablations: no autoencoder at {ae / MODEL} (train the run first: `pincode train ae`)")
    names = applicable_ablations(config.model) if ablations is None else ablations
    results: dict[str, StageResult] = {}
    for name in names:
        out = run_dir / FOLDER / name
        if not resume and out.exists():
            shutil.rmtree(out)
        out.mkdir(parents=True, exist_ok=True)
        if not (out / "ae" / MODEL / "config.json").is_file():
            shutil.copytree(ae, out / "ae", dirs_exist_ok=True)
        ablated = dataclasses.replace(config, model=ablate(config.model, name))
        results[name] = train_cde(dataset_path, ablated, out, logger=logger, resume=resume, progress=progress)
        if known_stage_name(ablated) is not None:  # trained for known inputs: fine-tuned as the full model is
            results[name] = train_known(dataset_path, ablated, out, logger=logger, resume=resume, progress=progress)
    return results

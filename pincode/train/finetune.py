"""Fine-tune a 10-robot model on a fleet dataset: N-robot spatial chunks of R-robot windows (paper Table III).

The paper scales its 10-robot model to 100 robots "without new parameters": the floor is split into
groups of 10 by the robots' initial positions and the same weights run on every group; fine-tuning
trains those shared weights on 10-robot chunks of the 100-robot data. Here a fleet dataset (built
with ``--top-n 100``) is seen through :class:`SpatialChunks`: each window of R robots becomes
``G = ceil(R / N)`` windows of N robots, the balanced spatial groups at t = 0 of
:func:`pincode.data.grouping.balanced_groups` (passengers of a topped-up group train too).
The stage then is the CDE stage's loop (frozen autoencoder, the model's own loss weights and
normalisation stats) started from the given model::

    OUT/finetune_<H>/  checkpoint.pt, metrics.json, model/   (model/: the fine-tuned artifact)
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pincode.core.errors import DataError
from pincode.data.batch import WindowBatch
from pincode.data.grouping import balanced_groups
from pincode.data.loader import Dataset, _gather, _gather_history
from pincode.model.artifact import load_artifact
from pincode.model.losses import weights_of
from pincode.train.config import LoopSettings
from pincode.train.data import DatasetSource
from pincode.train.distributed import init_distributed
from pincode.train.logger import Logger
from pincode.train.loop import total_steps, train_loop
from pincode.train.objectives import ForecastObjective
from pincode.train.stage_config import StageConfig
from pincode.train.stages import (
    CHECKPOINT,
    StageResult,
    _check_horizon,
    _done,
    _forecast_evaluator,
    _fresh,
    _progress,
    _setup,
    finish_on_every_rank,
)


class SpatialChunks(Dataset):
    """A dataset of R-robot windows seen as ``G = ceil(R / N)`` times as many N-robot windows.

    Chunk ``i`` of a split is group ``i % G`` of window ``i // G``; the groups of a window are computed
    on first use from its t = 0 positions and cached. ``top_n`` is N; ``id`` is ``<id>/groups<N>``.

    Args:
        path: the fleet dataset folder.
        group_size: N, the model's robots.
    """

    def __init__(self, path: str | Path, group_size: int) -> None:
        super().__init__(path)
        if not 1 <= group_size <= self.top_n:
            raise DataError(f"dataset {self.id} has {self.top_n} robots per window; cannot cut groups of {group_size}")
        self.fleet_size = self.top_n
        self.group_size = int(group_size)
        self.groups = -(-self.fleet_size // self.group_size)
        self.fleet_id = self.id
        self.id = f"{self.fleet_id}/groups{self.group_size}"
        self.top_n = self.group_size
        self._members: dict[tuple[str, int], np.ndarray] = {}

    def n_windows(self, split: str) -> int:
        return super().n_windows(split) * self.groups

    def members(self, split: str, window: int) -> np.ndarray:
        """``(G, N)`` slot indices of window ``window`` (position within ``split``), by group."""
        key = (split, int(window))
        if key not in self._members:
            start = np.asarray(self.series[np.asarray(self.offsets(split)[window])][:, :2], dtype=np.float64)
            self._members[key] = balanced_groups(start, self.group_size).members
        return self._members[key]

    def take(
        self,
        split: str,
        idx: np.ndarray,
        horizon_s: int,
        history_s: int = 0,
        inputs: str = "logged",
        kinematics: Any = None,
    ) -> WindowBatch:
        """Chunks ``idx`` (positions within ``split``) as one N-robot :class:`WindowBatch`; ``history_s > 0``
        adds each chunk robot's past (as :meth:`Dataset.take`). Logged inputs only (the fleet fine-tune)."""
        if inputs != "logged":
            raise ValueError(f"the fleet fine-tune reads logged inputs only, got inputs={inputs!r}")
        horizon_s = self._check_horizon(horizon_s)
        history_s = self._check_history(history_s)
        idx = np.asarray(idx, dtype=np.int64)
        windows, group = idx // self.groups, idx % self.groups
        base = np.asarray(self.offsets(split)[windows])  # (B, R)
        slots = (
            np.stack([self.members(split, w)[g] for w, g in zip(windows.tolist(), group.tolist())])
            if len(idx)
            else np.zeros((0, self.group_size), dtype=np.int64)
        )
        offsets = np.take_along_axis(base, slots, axis=1)  # (B, N)
        poses, controls = _gather(self.series, offsets, horizon_s)
        history = _gather_history(self.series, offsets, history_s) if history_s else None
        return WindowBatch(
            poses=poses,
            controls=controls,
            window_id=torch.from_numpy(windows + self.first_window_id(split)),
            history=history,
        )


def finetune_fleet(
    dataset_path: str | Path,
    init: str | Path,
    config: StageConfig,
    out_dir: str | Path,
    horizon_s: int | None = None,
    logger: Logger | None = None,
    resume: bool = False,
    progress: bool = False,
) -> StageResult:
    """Fine-tune the model at ``init`` on N-robot spatial chunks of the fleet dataset at ``dataset_path``.

    Args:
        dataset_path: a fleet dataset (``--top-n`` R >= the model's N).
        init: a model artifact folder (a ``joint`` or ``per_robot`` PINCoDE of N robots).
        config: the profile's stages config; the stage uses ``train.curriculum``'s ``lr`` and ``lr_min``
            with ``train.cde``'s ``epochs``, ``max_steps`` and ``batch_size`` (chunks), ``eval_*``,
            ``precision``, ``seed``.
        out_dir: writes ``OUT/finetune_<H>/``.
        horizon_s: training horizon [s] (default ``train.horizon_s``, 60 s).

    Returns:
        The stage's :class:`StageResult` (validation ``ade_m@h`` on the chunks of the val split, beside
        ``unicycle_ade_m@h``); the artifact is ``OUT/finetune_<H>/model``.
    """
    info = init_distributed()
    tc = config.train
    horizon = int(horizon_s or tc.horizon_s)
    stage = f"finetune_{horizon}"
    folder = Path(out_dir) / stage
    if (done := _done(folder, resume)) is not None:
        return done
    init = Path(init)
    if not (init / "config.json").is_file():
        raise DataError(f"{stage}: no model at {init} (give a model artifact folder, e.g. RUN/cde_60/model)")
    model = load_artifact(init)
    if not hasattr(model, "freeze_autoencoder"):
        raise DataError(f"{stage}: {init} is not a PINCoDE model")
    chunks = SpatialChunks(dataset_path, int(model.config.n_robots))
    _check_horizon(chunks, horizon, stage)
    _fresh(folder, resume, info)
    started = time.monotonic()
    config = dataclasses.replace(config, model=model.config)
    log = _setup(config, logger, stage, info)
    model.freeze_autoencoder()
    model.train()
    objective = ForecastObjective(model, weights_of(model.config))
    schedule = dataclasses.replace(tc.cde, lr=tc.curriculum.lr, lr_min=tc.curriculum.lr_min)
    source = DatasetSource(chunks, "train", horizon, schedule.batch_size, seed=tc.seed, history_s=model.history_s)
    settings = LoopSettings.from_schedule(schedule, tc)
    result = train_loop(
        objective,
        source,
        settings,
        checkpoint_path=folder / CHECKPOINT,
        logger=log,
        evaluate=_forecast_evaluator(chunks, horizon, tc),
        resume=resume,
        progress=_progress(f"train {stage}", total_steps(settings, source), info.is_main and progress),
        dist_info=info,
    )
    return finish_on_every_rank(info, stage, folder, model, result, started, chunks, config)

"""Training: the one loop, checkpoints, DDP, objectives and the stages (docs/training.md).

Public API:

- ``TrainConfig`` (profile ``[train]``) with one ``Schedule`` per stage kind (``[train.cde]``,
  ``[train.curriculum]``, ``[train.autoencoder]``), ``LoopSettings`` (``LoopSettings.from_schedule``);
- ``train_loop``, ``LoopResult``, ``total_steps``: the one loop every trainable forecaster uses;
- ``ForecastObjective`` (any ``forecast`` module), ``AutoencoderObjective``;
- ``BatchSource``, ``DatasetSource``, ``TensorSource``: what the loop draws batches from;
- ``save_checkpoint``, ``load_checkpoint``, ``NonFiniteError``;
- ``Logger``, ``MemoryLogger``, ``NullLogger``, ``PrefixLogger``: the loop's logging interface;
- ``train_autoencoder``, ``train_cde``, ``train_curriculum``, ``load_stage_config``, ``StageConfig``,
  ``StageResult``: the stages; ``select_stage``, ``Selection``: which stage is the run's model;
- ``finetune_fleet`` (100-robot fine-tuning), ``train_ablations``.

Also :mod:`~pincode.train.distributed` (``init_distributed``, ``DistInfo``, ``shard``) and
:mod:`~pincode.train.metrics` (training-time ADE per horizon).
"""

from __future__ import annotations

from pincode.lazy import lazy_exports

_EXPORTS = {
    "TrainConfig": "pincode.train.config",
    "Schedule": "pincode.train.config",
    "LoopSettings": "pincode.train.config",
    "train_loop": "pincode.train.loop",
    "LoopResult": "pincode.train.loop",
    "total_steps": "pincode.train.loop",
    "ForecastObjective": "pincode.train.objectives",
    "AutoencoderObjective": "pincode.train.objectives",
    "BatchSource": "pincode.train.data",
    "DatasetSource": "pincode.train.data",
    "TensorSource": "pincode.train.data",
    "save_checkpoint": "pincode.train.checkpoint",
    "load_checkpoint": "pincode.train.checkpoint",
    "NonFiniteError": "pincode.train.checkpoint",
    "Logger": "pincode.train.logger",
    "MemoryLogger": "pincode.train.logger",
    "NullLogger": "pincode.train.logger",
    "PrefixLogger": "pincode.train.logger",
    "train_autoencoder": "pincode.train.stages",
    "train_cde": "pincode.train.stages",
    "train_curriculum": "pincode.train.stages",
    "load_stage_config": "pincode.train.stages",
    "StageConfig": "pincode.train.stages",
    "StageResult": "pincode.train.stages",
    "select_stage": "pincode.train.selection",
    "Selection": "pincode.train.selection",
    "finetune_fleet": "pincode.train.finetune",
    "train_ablations": "pincode.train.ablations",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

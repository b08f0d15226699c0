"""Training: the one loop, checkpoints, DDP, objectives and the stages (docs/training.md).

Modules (import them directly; nothing is loaded at ``import pincode.train``):

- ``config``: ``TrainConfig`` (profile ``[train]``) with one ``Schedule`` per stage kind (``[train.cde]``,
  ``[train.curriculum]``, ``[train.autoencoder]``), ``LoopSettings`` (``LoopSettings.from_schedule``);
- ``loop``: ``train_loop``, ``LoopResult``, ``total_steps``;
- ``objectives``: ``ForecastObjective`` (any ``forecast`` module), ``AutoencoderObjective``;
- ``data``: ``BatchSource``, ``DatasetSource``, ``TensorSource``;
- ``checkpoint``: ``save_checkpoint``, ``load_checkpoint``, ``NonFiniteError``;
- ``distributed``: ``init_distributed``, ``DistInfo``, ``shard``;
- ``logger``: ``Logger``, ``MemoryLogger``, ``NullLogger``, ``PrefixLogger``;
- ``metrics``: training-time ADE per horizon;
- ``stages``: ``train_autoencoder``, ``train_cde``, ``train_curriculum``, ``load_stage_config``, ``StageResult``.
"""

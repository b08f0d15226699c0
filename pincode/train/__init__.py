"""Training: the one loop, checkpoints, DDP, the stages and the learned baselines' training (docs/training.md).

What users import:

- ``TrainConfig``: profile ``[train]``
- ``StageConfig``: ``[model]`` with ``[train]``
- ``train_autoencoder``: the stages, in the retrain's order
- ``train_cde``
- ``train_curriculum``
- ``train_ablations``
- ``train_baseline``: a learned baseline, PINCoDE's schedule and budget
- ``select_stage``: which stage is the run's model

Everything else is reachable by its module (``pincode.train.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "TrainConfig": "pincode.train.config",
    "StageConfig": "pincode.train.stage_config",
    "train_autoencoder": "pincode.train.stages",
    "train_cde": "pincode.train.stages",
    "train_curriculum": "pincode.train.stages",
    "train_ablations": "pincode.train.ablations",
    "train_baseline": "pincode.train.baselines",
    "select_stage": "pincode.train.selection",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

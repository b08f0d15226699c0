"""``StageConfig``: what every training stage is given, the ``[model]`` and ``[train]`` configs together.

A light module (no torch), so that :mod:`pincode.settings` can hold one without loading the trainer;
``Settings.load(profile).stage`` builds it from a profile, ``pincode.settings.overridden`` applies options.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pincode.model.config import ModelConfig
from pincode.train.config import TrainConfig


@dataclass(frozen=True)
class StageConfig:
    """Everything a stage needs: the model and the training configs."""

    model: ModelConfig = field(default_factory=ModelConfig)
    """Architecture (profile ``[model]``)."""
    train: TrainConfig = field(default_factory=TrainConfig)
    """Optimisation and stages (profile ``[train]``)."""

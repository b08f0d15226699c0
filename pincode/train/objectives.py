"""Training objectives: modules whose forward returns the loss terms the loop optimises and logs.

The loop (and DDP) call ``objective(poses, controls, dt_s) -> {"loss": ..., <term>: ...}`` with
``poses (B, R, T, 3)`` and ``controls (B, R, T, 2)`` of a window batch.

- :class:`ForecastObjective`: any ``nn.Module`` with ``forecast`` (PINCoDE, the trainable
  baselines) scored with the physics-informed loss of :mod:`pincode.model.losses`;
- :class:`AutoencoderObjective`: the PINCoDE autoencoder's reconstruction of the window's poses.
"""

from __future__ import annotations

from typing import Callable, cast

import torch
from torch import nn

from pincode.model.history import reads_plan_context
from pincode.model.losses import LossWeights, forecast_losses
from pincode.model.pincode_model import PINCoDE


class ForecastObjective(nn.Module):
    """``W_pred L_pred + W_uni L_uni + W_acc L_acc`` of ``model.forecast`` on a batch.

    Args:
        model: an ``nn.Module`` implementing ``forecast(initial_pose, controls, dt_s)``.
        weights: the loss weights; a term with weight 0 is logged but not optimised.
    """

    def __init__(self, model: nn.Module, weights: LossWeights) -> None:
        super().__init__()
        self.model = model
        self.weights = weights

    def forward(
        self,
        poses: torch.Tensor,
        controls: torch.Tensor,
        dt_s: float,
        history: torch.Tensor | None = None,
        plan_context: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """``history`` (the window's past, for a model with a history encoder) and ``plan_context`` (each
        robot's, for a model that reads it) are passed to ``forecast``."""
        extra = {} if history is None else {"history": history}
        if plan_context is not None and reads_plan_context(self.model):
            extra["plan_context"] = plan_context
        # any model with ``forecast``; nn.Module.__getattr__ types the attribute as Tensor | Module
        forecast = cast(Callable[..., torch.Tensor], self.model.forecast)
        pred = forecast(poses[:, :, 0], controls, dt_s, **extra)
        return forecast_losses(pred, poses, controls, dt_s, self.weights)


class AutoencoderObjective(nn.Module):
    """Reconstruction MSE of the autoencoder on the poses of the batch (normalised features).

    Returns ``{"loss": feature MSE, "recon_m": mean position error [m]}``.
    """

    def __init__(self, model: PINCoDE) -> None:
        super().__init__()
        self.model = model

    def forward(
        self, poses: torch.Tensor, controls: torch.Tensor, dt_s: float, plan_context: torch.Tensor | None = None
    ) -> dict[str, torch.Tensor]:
        """``plan_context`` (what the loop passes a model that reads it) is not the autoencoder's concern."""
        samples = self.model.autoencoder_poses(poses.float())
        loss = self.model.autoencoder.feature_error(samples)
        with torch.no_grad():
            recon = self.model.autoencoder(samples)
            error = torch.linalg.vector_norm(recon[..., :2] - samples[..., :2], dim=-1).mean()
        return {"loss": loss, "recon_m": error}

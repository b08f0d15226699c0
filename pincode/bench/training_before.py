"""The trainer as issue 16 found it: the *before* of ``pincode bench training``'s before/after.

Issue 16 timed the demo model's training at 19 windows/s with batches of 16 windows on both cores
of the AVX2 AMD EPYC. Three things have changed in the trainer since, each the same numbers to float
rounding for a window: the solver (plain ``torchcde.cdeint`` then, :class:`~pincode.model.fixed_rk4.FixedRK4`
now; ``tests/model/test_fixed_rk4.py``), how the history encoder averages its step MLP (the MLP's
output per step then, :func:`~pincode.model.history.pooled_mean` now; ``tests/model/test_history_encoder.py``)
and the batch (16 then, the profile's ``[train.cde] batch_size`` now, chosen by measurement). The
bench trains today's model both ways in one run on the same threads; this module holds the *before*
settings and the per-step reference, which the library never uses.
"""

from __future__ import annotations

import torch
from torch import nn

BEFORE_BATCH = 16
"""Windows per step of the demo's CDE stage when issue 16 was filed (``[train.cde] batch_size``)."""
BEFORE_SOLVER = "torchcde"
"""The latent solver then: plain ``torchcde.cdeint`` (:class:`~pincode.model.solver.TorchcdeRK4`)."""


def per_step_mean(step: nn.Sequential, feats: torch.Tensor, weight: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The mean of ``step(feats)`` over the logged steps, the MLP run on every step (the encoder's first form).

    Args and returns as :func:`pincode.model.history.pooled_mean`: ``feats (B, R, Hh, F)``,
    ``weight (B, R, Hh)`` -> ``(B, R, out)`` mean and ``(B, R, 1)`` count.
    """
    w = weight.unsqueeze(-1)
    count = w.sum(dim=2)
    return (step(feats) * w).sum(dim=2) / count.clamp_min(1.0), count


def use_per_step_history(model: nn.Module) -> None:
    """Make ``model``'s history encoder (if it has one) average its step MLP per step, as it first did."""
    encoder = getattr(model, "history_encoder", None)
    if encoder is not None:
        encoder.pool = per_step_mean

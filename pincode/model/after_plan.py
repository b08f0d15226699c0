"""The after-plan head: where a robot goes once the plans known at the start end.

A known-at-start reference ends with the last plan issued by then; after it the reference reads
"at rest" (:func:`~pincode.model.control_path.idle_after_motion`). The logged robots mostly move on
(the next plan part is issued later), and a CDE driven by a still path barely moves its latent, so
PINCoDE's forecast stands still there. The head adds a learnt drift over those samples only:

    v_t = MAX_SPEED_MPS * tanh(net([context, tau_t, cos(theta_t - phi), sin(theta_t - phi)]))   (2,)
    p_t += sum_{s <= t} idle_s * R(theta_s) v_s * dt

with ``tau_t`` the time since the known plans ended ``/ time_scale_s``, ``theta_t`` the predicted
heading, ``v_t`` (forward, lateral) in the robot's predicted heading frame [m/s] and ``R`` its
rotation into the site's axes. The context is what the field reads (history summary, plan context,
start in the site's frame, where the model has them). The last layer starts at zero, so a model
with the head starts as the model without it, and samples before the end of the known plans never
change. The drift reads headings only relative to the site's orientation ``phi`` and positions only
through the context, so the frame invariance of the model holds (``tests/model/test_frame_invariance.py``).
"""

from __future__ import annotations

import torch
from torch import nn

from pincode.model.mlp import mlp, zero_last

MAX_SPEED_MPS = 1.5
"""Bound on each component of the head's drift velocity [m/s] (above the fleet's top speed)."""

HEAD_LAYERS = 3
"""Linear layers of the head's network (two hidden layers)."""


class AfterPlanHead(nn.Module):
    """A learnt drift over the samples after the known plans end, added to the decoded positions.

    Args:
        width: hidden width of the network (>= 1).
        context_features: width of the per-robot context it reads (0: none).
        phi: the site's orientation [rad] (``NormStats.phi``).
        time_scale_s: the model's time normalisation [s].
    """

    def __init__(self, width: int, context_features: int, phi: float, time_scale_s: float) -> None:
        super().__init__()
        if width < 1:
            raise ValueError(f"after_plan_head: width must be >= 1, got {width}")
        self.context_features = context_features
        self.phi = float(phi)
        self.time_scale_s = float(time_scale_s)
        self.net = mlp(context_features + 3, width, 2, HEAD_LAYERS)
        zero_last(self.net)

    def forward(
        self, poses: torch.Tensor, idle: torch.Tensor, dt_s: float, context: torch.Tensor | None
    ) -> torch.Tensor:
        """Poses with the drift added.

        Args:
            poses: ``(B, R, T, 3)`` decoded poses [m, m, rad] in the site's axes.
            idle: ``(B, R, T)`` 1.0 at the samples after the known plans end (``idle_after_motion``).
            dt_s: sample spacing [s].
            context: ``(B, R, context_features)`` per-robot context, or None when ``context_features == 0``.

        Returns:
            ``(B, R, T, 3)``: positions moved by the accumulated drift, headings unchanged.
        """
        idle = idle.to(poses.dtype)
        theta = poses[..., 2]
        rest = torch.cumsum(idle, dim=-1) * (dt_s / self.time_scale_s)  # (B, R, T)
        heading = theta - self.phi  # in the site's frame
        parts = [rest.unsqueeze(-1), torch.cos(heading).unsqueeze(-1), torch.sin(heading).unsqueeze(-1)]
        if self.context_features:
            if context is None:
                raise ValueError("the after-plan head reads a per-robot context and got none")
            parts.insert(0, context.unsqueeze(2).expand(*theta.shape, self.context_features).to(poses.dtype))
        local = MAX_SPEED_MPS * torch.tanh(self.net(torch.cat(parts, dim=-1)))  # (B, R, T, 2) forward, lateral
        cos, sin = torch.cos(theta), torch.sin(theta)
        step = torch.stack((cos * local[..., 0] - sin * local[..., 1], sin * local[..., 0] + cos * local[..., 1]), -1)
        moved = torch.cumsum(step * (idle * dt_s).unsqueeze(-1), dim=2)  # (B, R, T, 2)
        return torch.cat((poses[..., :2] + moved, poses[..., 2:]), dim=-1)

"""A plain torchcde implementation of the joint PINCoDE forecast: the yardstick the library is timed against.

Written the way torchcde's own example writes a neural CDE (an ``nn.Module`` ``func(t, z)`` that
returns ``(batch, hidden, input)``, ``hermite_cubic_coefficients_with_backward_differences``,
``CubicSpline``, ``cdeint(method="rk4", options={"step_size": ...})``), with the library model's
own weights (its encoder, vector-field and decoder MLPs, copied) and the same maths, but none of
``pincode.model``'s code on the forecast path. The library's forecast and this one therefore do
the same work, FLOP for FLOP, and the ratio of their times is what the library's layers cost
(or save). The bench checks that both give the same poses on the run it times.

Only the joint layout without the fleet unicycle prior (the paper's model, docs/model.md): this is a
reference for the paper-size figure, not a second implementation of every option.

The forecast, for ``initial_pose`` ``(B, R, 3)`` [m, m, rad] and ``controls`` ``(B, R, T, 2)``
[m/s, rad/s] at spacing ``dt`` [s]:

1. ``S_0 = ((x - x_mean) / s, (y - y_mean) / s, cos th, sin th)`` per robot, flattened to
   ``(B, 4R)``; ``z0 = E(S_0)`` ``(B, L)`` (with the stats' site orientation ``phi != 0``, the
   position is first rotated by ``-phi`` about the mean and ``th`` is ``th - phi``, as the model does);
2. ``X(t_k) = [t_k / tau, D_1 / s, Th_1, ..., D_R / s, Th_R]`` ``(B, T, 1 + 2R)``, ``D`` and ``Th``
   the trapezoidal integrals of ``v`` and ``omega`` (``s = pos_std``, ``tau = time_scale_s``);
3. ``dz = f(z) dX`` with ``f(z) = scale * tanh(MLP(z))`` viewed ``(B, L, 1 + 2R)``, RK4 at the
   model's fixed step, the latent at every knot ``(B, T, L)``;
4. ``D(z)`` ``(B, T, 4R)`` back to poses, heading by atan2 (rotated back by ``phi``): ``(B, R, T, 3)``.
"""

from __future__ import annotations

import copy
import math
import time
from typing import TYPE_CHECKING

import torch
import torchcde
from torch import nn

if TYPE_CHECKING:
    from pincode.model.pincode_model import PINCoDE


class ReferenceField(nn.Module):
    """``func(t, z) -> (B, L, C)``: ``scale * net(z)`` (the net ends in tanh), as torchcde expects."""

    def __init__(self, net: nn.Module, latent: int, channels: int, scale: float = 1.0) -> None:
        super().__init__()
        self.net, self.latent, self.channels, self.scale = net, latent, channels, scale

    def forward(self, t: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        out = self.net(z).view(z.shape[0], self.latent, self.channels)
        return out * self.scale if self.scale != 1.0 else out


class TorchcdeReference:
    """The joint forecast of ``model`` in plain torch + torchcde (copies of its weights; see the module doc).

    Attributes:
        last_seconds: wall seconds of the phases of the last :meth:`forecast`
            (``encode``, ``path``, ``solve``, ``decode``).

    Raises:
        ValueError: ``model`` is not a joint model without the fleet unicycle prior.
    """

    def __init__(self, model: PINCoDE) -> None:
        config = model.config
        if config.layout != "joint" or config.uses_joint_unicycle_prior or not config.controls:
            raise ValueError(
                "TorchcdeReference: only the joint layout with controls and without the fleet unicycle "
                f"prior (the paper's model); got layout={config.layout!r}, "
                f"joint_unicycle_prior={config.joint_unicycle_prior}, controls={config.controls}"
            )
        self.robots = config.n_robots
        self.latent = config.latent_size
        self.channels = 1 + 2 * config.n_robots
        self.step_s, self.time_scale_s = config.step_s, config.time_scale_s
        stats = model.stats
        self.x_mean, self.y_mean, self.pos_std = stats.x_mean, stats.y_mean, stats.pos_std
        self.phi = stats.phi
        self.encoder = copy.deepcopy(model.autoencoder.encoder).eval()
        self.decoder = copy.deepcopy(model.autoencoder.decoder).eval()
        self.field = ReferenceField(
            copy.deepcopy(model.vector_field.net).eval(), self.latent, self.channels, config.field_scale
        )
        self.last_seconds: dict[str, float] = {}

    def forecast(self, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
        """``(B, R, 3)`` poses at t = 0 and ``(B, R, T, 2)`` controls -> ``(B, R, T, 3)`` poses."""
        if initial_pose.shape[1] != self.robots or controls.shape[:2] != initial_pose.shape[:2]:
            raise ValueError(
                f"TorchcdeReference: expected (B, {self.robots}, 3) poses and (B, {self.robots}, T, 2) "
                f"controls, got {tuple(initial_pose.shape)} and {tuple(controls.shape)}"
            )
        clock = time.perf_counter()
        seconds = {}
        b, r, t, _ = controls.shape
        x, y, th = initial_pose.float().unbind(-1)
        if self.phi:  # the site's frame: rotated by -phi about the mean
            cp, sp = math.cos(self.phi), math.sin(self.phi)
            dx, dy = x - self.x_mean, y - self.y_mean
            x, y, th = self.x_mean + cp * dx + sp * dy, self.y_mean - sp * dx + cp * dy, th - self.phi
        features = torch.stack(
            ((x - self.x_mean) / self.pos_std, (y - self.y_mean) / self.pos_std, torch.cos(th), torch.sin(th)), dim=-1
        ).reshape(b, 4 * r)
        z0 = self.encoder(features)
        seconds["encode"], clock = time.perf_counter() - clock, time.perf_counter()

        times = torch.arange(t, dtype=torch.float32) * dt_s
        c = controls.float()
        increments = (c[:, :, :-1] + c[:, :, 1:]) * (0.5 * dt_s) / torch.tensor([self.pos_std, 1.0])
        integrals = torch.cat((torch.zeros(b, r, 1, 2), torch.cumsum(increments, dim=2)), dim=2)  # (B, R, T, 2)
        path = torch.cat(
            (
                (times / self.time_scale_s).expand(b, t).unsqueeze(-1),
                integrals.permute(0, 2, 1, 3).reshape(b, t, 2 * r),
            ),
            dim=-1,
        )  # (B, T, 1 + 2R)
        coeffs = torchcde.hermite_cubic_coefficients_with_backward_differences(path, t=times)
        spline = torchcde.CubicSpline(coeffs, t=times)
        seconds["path"], clock = time.perf_counter() - clock, time.perf_counter()

        z = torchcde.cdeint(
            X=spline, func=self.field, z0=z0, t=times, adjoint=False, method="rk4", options={"step_size": self.step_s}
        )  # (B, T, L)
        seconds["solve"], clock = time.perf_counter() - clock, time.perf_counter()

        out = self.decoder(z).float().view(b, t, r, 4)
        poses = torch.stack(
            (
                out[..., 0] * self.pos_std + self.x_mean,
                out[..., 1] * self.pos_std + self.y_mean,
                torch.atan2(out[..., 3], out[..., 2]),
            ),
            dim=-1,
        )
        if self.phi:
            cp, sp = math.cos(self.phi), math.sin(self.phi)
            dx, dy = poses[..., 0] - self.x_mean, poses[..., 1] - self.y_mean
            heading = torch.atan2(torch.sin(poses[..., 2] + self.phi), torch.cos(poses[..., 2] + self.phi))
            poses = torch.stack((self.x_mean + cp * dx - sp * dy, self.y_mean + sp * dx + cp * dy, heading), dim=-1)
        seconds["decode"] = time.perf_counter() - clock
        self.last_seconds = seconds
        return poses.permute(0, 2, 1, 3)

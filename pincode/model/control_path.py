"""The control path that drives the latent CDE: ``X(t) = [t, cumsum(v dt), cumsum(omega dt)]``.

With ``idle`` (per robot) a fourth channel counts the time after the controls' last motion over the
horizon, so the field has its own column for what a robot does once the plans known at the start end.

Normalisation puts the path in the units of the autoencoder's pose features, so that the unicycle
is representable by a tanh-bounded vector field: the distance channel is divided by ``pos_std``
(the scale of the normalised positions, so ``d(x / pos_std) / dX_v = cos(theta)``) and the
heading channel stays in radians (``d cos(theta) / dX_omega = -sin(theta)``); every entry of the
ideal field is then within [-1, 1]. (Dividing by ``v_std`` / ``omega_std`` and a time scale instead
asks for entries of ``omega_std * time_scale`` ~ 8, beyond the tanh.) Time is ``t / time_scale_s``
so the path grows by O(1) per ``time_scale_s`` at every horizon. The cumulative sums are
trapezoidal: ``X_0 = 0`` and ``X_k - X_{k-1} = (c_{k-1} + c_k) dt / 2`` (the logged controls are
instantaneous samples; the unicycle baseline interpolates them linearly in the same way).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from pincode.core.stats import NormStats


@dataclass(frozen=True)
class ControlPath:
    """Knots of a control path.

    Attributes:
        values: ``(*batch, T, C)`` path values at the knots (dimensionless).
        times: ``(T,)`` knot times [s], ``0, dt, 2 dt, ...``; the solver evaluates the latent there.
    """

    values: torch.Tensor
    times: torch.Tensor


AT_REST = 1e-3
"""A control sample with ``|v| <= AT_REST`` [m/s] and ``|omega| <= AT_REST`` [rad/s] is at rest."""


def moving_samples(controls: torch.Tensor) -> torch.Tensor:
    """``(B, R, T)`` bool: the samples of ``controls (B, R, T, 2)`` that move (above :data:`AT_REST`)."""
    return (controls.abs() > AT_REST).any(dim=-1)


def idle_after_motion(controls: torch.Tensor) -> torch.Tensor:
    """``(B, R, T)`` 1.0 at the samples after the controls' last motion over the horizon, else 0.0.

    For the references known at the start, the samples after the plans known then end (or after a
    final stop); for a robot whose controls never move, every sample. ``controls``: ``(B, R, T, 2)``
    ``v, omega`` [m/s, rad/s], read as given (before any correction: a learnt turn-rate bias would make
    every sample move).
    """
    moving = moving_samples(controls).to(controls.dtype)  # (B, R, T)
    ahead = torch.flip(torch.cummax(torch.flip(moving, (-1,)), dim=-1).values, (-1,))  # motion now or later
    return 1.0 - ahead


def control_path(
    controls: torch.Tensor,
    dt_s: float,
    stats: NormStats,
    time_scale_s: float,
    joint: bool,
    use_controls: bool = True,
    idle: torch.Tensor | None = None,
) -> ControlPath:
    """Build the control path from reference controls.

    Args:
        controls: ``(B, R, T, 2)`` reference ``v, omega`` [m/s, rad/s] at spacing ``dt_s``.
        dt_s: sample spacing [s].
        stats: train-split statistics (``pos_std``).
        time_scale_s: time normalisation [s].
        joint: ``True``: one path for the fleet, ``(B, T, 1 + 2R)`` channels
            ``[t, cv_1, comega_1, ..., cv_R, comega_R]``; ``False``: one per robot, ``(B, R, T, 3)``.
        use_controls: ``False`` keeps only the time channel (the ``node_no_controls`` ablation).
        idle: ``(B, R, T)`` :func:`idle_after_motion` of the controls given, or None; per robot with controls
            only: a fourth channel, the time spent after the controls' last motion ``/ time_scale_s``
            (trapezoid), ``(B, R, T, 4)``.

    Returns:
        The :class:`ControlPath` (knots at ``t = 0, dt, ..., (T-1) dt``).
    """
    if controls.ndim != 4 or controls.shape[-1] != 2:
        raise ValueError(f"controls must be (batch, robot, time, 2), got {tuple(controls.shape)}")
    b, r, t, _ = controls.shape
    if t < 2:
        raise ValueError(f"controls need at least 2 time samples to build a path, got {t}")
    controls = controls.float()
    times = torch.arange(t, dtype=torch.float32, device=controls.device) * dt_s
    scale = torch.tensor([stats.pos_std, 1.0], dtype=torch.float32, device=controls.device)
    steps = (controls[:, :, :-1] + controls[:, :, 1:]) * (0.5 * dt_s) / scale  # trapezoid: samples are instantaneous
    cum = torch.cat((torch.zeros_like(controls[:, :, :1]), torch.cumsum(steps, dim=2)), dim=2)  # (B, R, T, 2)
    time_channel = (times / time_scale_s).expand(b, r, t).unsqueeze(-1)
    if joint:
        time_channel = time_channel[:, 0]  # (B, T, 1)
        if not use_controls:
            return ControlPath(time_channel.contiguous(), times)
        fleet = cum.permute(0, 2, 1, 3).reshape(b, t, 2 * r)
        return ControlPath(torch.cat((time_channel, fleet), dim=-1), times)
    if not use_controls:
        return ControlPath(time_channel.contiguous(), times)
    if idle is None:
        return ControlPath(torch.cat((time_channel, cum), dim=-1), times)
    if idle.shape != (b, r, t):
        raise ValueError(f"idle must be (batch, robot, time) = {(b, r, t)}, got {tuple(idle.shape)}")
    rest = (idle[:, :, :-1] + idle[:, :, 1:]).float() * (0.5 * dt_s / time_scale_s)
    idle_channel = torch.cat((torch.zeros_like(rest[:, :, :1]), torch.cumsum(rest, dim=2)), dim=2).unsqueeze(-1)
    return ControlPath(torch.cat((time_channel, cum, idle_channel), dim=-1), times)


def path_channels(n_robots: int, joint: bool, use_controls: bool, idle: bool = False) -> int:
    """Number of path channels: 1 without controls, else 1 + 2N (joint) or 3 (per robot), 4 with ``idle``."""
    if not use_controls:
        return 1
    return 1 + 2 * n_robots if joint else 3 + int(idle)

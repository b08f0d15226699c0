"""The unicycle integrator: reference controls integrated from an initial pose (RK4), the physics every layer shares.

Kinematics, per robot: ``dx/dt = v cos(theta)``, ``dy/dt = v sin(theta)``, ``dtheta/dt = omega``.
Controls are given at the samples ``t_k = k * dt_s``; inside a step they are interpolated linearly
(RK4's midpoint stages see ``(u_k + u_{k+1}) / 2``), so constant controls draw an exact circle up
to RK4's ``O(dt^4)`` error. Everything is vectorised over ``(batch, robot)``; the only loop is over
time.
"""

from __future__ import annotations

import torch

from pincode.core.angles import wrap_angle
from pincode.core.errors import DataError


def check_forecast_inputs(initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> None:
    """Refuse inputs that do not match the ``forecast(initial_pose, controls, dt_s)`` contract, naming
    what arrived."""
    if initial_pose.ndim != 3 or initial_pose.shape[-1] != 3:
        raise DataError(f"initial_pose must be (batch, robot, 3), got {tuple(initial_pose.shape)}")
    if controls.ndim != 4 or controls.shape[-1] != 2 or controls.shape[:2] != initial_pose.shape[:2]:
        raise DataError(
            f"controls must be (batch, robot, time, 2) with batch, robot = {tuple(initial_pose.shape[:2])}, "
            f"got {tuple(controls.shape)}"
        )
    if controls.shape[2] < 1:
        raise DataError("controls must hold at least one sample (t = 0)")
    if not dt_s > 0:
        raise DataError(f"dt_s must be > 0, got {dt_s}")


def _unicycle_rate(pose: torch.Tensor, control: torch.Tensor) -> torch.Tensor:
    """``(..., 3)`` time derivative of ``pose (..., 3)`` under ``control (..., 2)``."""
    v, omega = control[..., 0], control[..., 1]
    theta = pose[..., 2]
    return torch.stack((v * torch.cos(theta), v * torch.sin(theta), omega), dim=-1)


def integrate_unicycle(initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
    """Integrate the unicycle with RK4 at the data rate.

    Args:
        initial_pose: ``(batch, robot, 3)`` ``x, y, theta`` at ``t = 0`` [m, m, rad].
        controls: ``(batch, robot, time, 2)`` ``v, omega`` [m/s, rad/s] at ``t = k * dt_s``.
        dt_s: sample spacing [s].

    Returns:
        ``(batch, robot, time, 3)`` poses; ``[:, :, 0]`` is ``initial_pose``; headings wrapped to
        ``(-pi, pi]``.
    """
    check_forecast_inputs(initial_pose, controls, dt_s)
    state = initial_pose
    out = [initial_pose]
    half = 0.5 * dt_s
    for k in range(controls.shape[2] - 1):
        u0, u1 = controls[:, :, k], controls[:, :, k + 1]
        um = 0.5 * (u0 + u1)
        k1 = _unicycle_rate(state, u0)
        k2 = _unicycle_rate(state + half * k1, um)
        k3 = _unicycle_rate(state + half * k2, um)
        k4 = _unicycle_rate(state + dt_s * k3, u1)
        state = state + (dt_s / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(state)
    poses = torch.stack(out, dim=2)
    return torch.cat((poses[..., :2], wrap_angle(poses[..., 2:])), dim=-1)

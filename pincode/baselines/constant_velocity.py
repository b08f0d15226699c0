"""Baseline ``constant_velocity``: the velocity at ``t = 0`` held for the whole horizon, as a floor.

It reads only the initial state: the pose and the odometry ``(v, omega)`` measured at ``t = 0``
(``controls[:, :, 0]``), never the future controls. The velocity vector is held in the site frame,
so each robot moves on a straight line along its initial heading and its heading stays constant:
``x_t = x_0 + v_0 cos(theta_0) t``, ``y_t = y_0 + v_0 sin(theta_0) t``, ``theta_t = theta_0``.
"""

from __future__ import annotations

import torch

from pincode.core.angles import wrap_angle
from pincode.core.unicycle import check_forecast_inputs


class ConstantVelocityForecaster:
    """Straight-line extrapolation of each robot's initial velocity (no controls, no learning)."""

    name = "constant_velocity"

    def forecast(self, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
        """``(batch, robot, time, 3)`` poses from ``initial_pose (batch, robot, 3)`` and ``controls[:, :, 0]``."""
        check_forecast_inputs(initial_pose, controls, dt_s)
        steps = controls.shape[2]
        t = torch.arange(steps, dtype=initial_pose.dtype, device=initial_pose.device) * dt_s  # (time,)
        v0 = controls[:, :, 0, 0:1]  # (batch, robot, 1)
        theta0 = initial_pose[..., 2:3]
        x = initial_pose[..., 0:1] + v0 * torch.cos(theta0) * t
        y = initial_pose[..., 1:2] + v0 * torch.sin(theta0) * t
        theta = wrap_angle(theta0).expand_as(x)
        return torch.stack((x, y, theta), dim=-1)

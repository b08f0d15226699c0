"""Baseline ``stationary``: every robot stays where it is, the floor any forecast must beat.

It reads only the initial pose (``initial_pose``) and returns it at every step: a fleet manager's
answer with no plan and no odometry. With known-at-t0 inputs most of a fleet is parked or waiting,
so this floor is much harder to beat there than with the logged future odometry.
"""

from __future__ import annotations

import torch

from pincode.core.unicycle import check_forecast_inputs


class StationaryForecaster:
    """Holds each robot's initial pose for the whole horizon (no controls, no learning)."""

    name = "stationary"

    def forecast(self, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
        """``(batch, robot, time, 3)``: ``initial_pose (batch, robot, 3)`` repeated over ``controls``' time axis."""
        check_forecast_inputs(initial_pose, controls, dt_s)
        return initial_pose.unsqueeze(2).expand(-1, -1, controls.shape[2], -1).clone()

"""Baseline ``unicycle``: the reference controls integrated from the initial pose, no learning.

The integrator itself is :func:`pincode.core.unicycle.integrate_unicycle` (the losses, the training
metrics and the calibration use it too).
"""

from __future__ import annotations

import torch

from pincode.core.unicycle import integrate_unicycle


class UnicycleForecaster:
    """Baseline ``unicycle``: the reference controls integrated from the initial pose (no learning)."""

    name = "unicycle"

    def forecast(self, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
        """``(batch, robot, time, 3)`` poses; see :func:`integrate_unicycle`."""
        return integrate_unicycle(initial_pose, controls, dt_s)

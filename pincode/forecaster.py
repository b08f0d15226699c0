"""The one interface every forecaster implements: PINCoDE, its ablations and every baseline.

``forecast(initial_pose, controls, dt_s) -> poses``: from the fleet's poses at ``t = 0`` and the
reference controls over the horizon, the poses at every sample of the horizon.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import torch


@runtime_checkable
class Forecaster(Protocol):
    """Anything that forecasts poses from an initial state and reference controls.

    ``forecast`` takes ``initial_pose`` ``(batch, robot, 3)`` [m, m, rad] and ``controls``
    ``(batch, robot, time, 2)`` [m/s, rad/s] at spacing ``dt_s`` [s], and returns poses
    ``(batch, robot, time, 3)``; ``poses[:, :, 0]`` is the (possibly reconstructed) initial pose and
    headings are wrapped to (-pi, pi].
    """

    name: str

    def forecast(self, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor: ...

"""The shared frame of the learned baselines: features in, per-step residuals out, poses back.

Every learned baseline (GRU, LSTM, TCN, transformer) is a :class:`ResidualForecaster`: it turns
``initial_pose (B, R, 3)`` and ``controls (B, R, T, 2)`` into an initial-state vector and a sequence
of ``T - 1`` step features, runs its ``core`` network over them, and accumulates the ``T - 1``
per-step residuals into poses ``(B, R, T, 3)``. The head that emits the residuals starts at zero,
so an untrained model predicts the base trajectory (standing still for ``increments``, the
unicycle for ``unicycle``).

Residual modes (``NetSpec.residual``):
- ``increments``: step ``k`` emits ``(dx, dy, dtheta)`` in the robot's body frame, in units of
  ``v_std * dt`` and ``omega_std * dt``; heading ``theta_{k+1} = theta_k + dtheta`` and the position
  increment is rotated by the mid-step heading (a learned discrete-time unicycle).
- ``unicycle``: the same residuals, accumulated in each robot's initial frame, correct the unicycle
  integration of the controls.

The initial state is read in the site's frame (``NetSpec.scales``: position relative to the train
mean rotated by ``-phi``, heading ``theta - phi``, :mod:`pincode.core.frame`); the residuals are in
body or initial frames. So rotating and translating a lake, scales recomputed, rotates and
translates the forecasts (``tests/model/test_frame_invariance.py``); ``phi = 0`` reads the map's frame.
"""

from __future__ import annotations

import torch
from torch import nn

from pincode.baselines.spec import NetSpec
from pincode.baselines.unicycle import check_forecast_inputs, integrate_unicycle
from pincode.core.angles import wrap_angle
from pincode.errors import DataError
from pincode.model.geometry import to_frame


class ResidualForecaster(nn.Module):
    """Base class: subclasses implement :meth:`core`; ``forecast`` follows the models'
    ``forecast(initial_pose, controls, dt_s)`` contract."""

    trained_horizon_s: int
    """Horizon [s] a loaded artifact was trained for, set by the evaluation's loaders (absent otherwise)."""

    def __init__(self, spec: NetSpec) -> None:
        super().__init__()
        self.spec = spec
        self.name = spec.name

    # -- subclasses ---------------------------------------------------------------------------
    def core(self, init: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
        """``init (S, init_features)``, ``steps (S, T-1, step_features)`` -> residuals ``(S, T-1, out_features)``."""
        raise NotImplementedError

    # -- shared -------------------------------------------------------------------------------
    def features(self, initial_pose: torch.Tensor, controls: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Scaled inputs in the sequence layout.

        Returns ``init (S, 4 G)`` and ``steps (S, T-1, 4 G)`` where ``G`` is the robots per sequence
        and ``S = B * R / G``.
        """
        sc = self.spec.scales
        batch, robots, steps_n, _ = controls.shape
        pose = initial_pose
        x0, y0 = sc.x_mean, sc.y_mean
        if sc.phi != 0.0:  # the site's frame (phi = 0: the map's, exactly as before phi existed)
            pose, x0, y0 = to_frame(initial_pose, sc.x_mean, sc.y_mean, sc.phi), 0.0, 0.0
        init = torch.stack(
            (
                (pose[..., 0] - x0) / sc.pos_std,
                (pose[..., 1] - y0) / sc.pos_std,
                torch.cos(pose[..., 2]),
                torch.sin(pose[..., 2]),
            ),
            dim=-1,
        )  # (B, R, 4)
        scaled = controls / controls.new_tensor((sc.v_std, sc.omega_std))
        step = torch.cat((scaled[:, :, :-1], scaled[:, :, 1:]), dim=-1)  # (B, R, T-1, 4)
        group = self.spec.group
        if self.spec.layout == "joint":
            if robots != group:
                raise DataError(f"{self.name} (joint layout) was built for {group} robots, got {robots}")
            init = init.reshape(batch, 4 * group)
            step = step.permute(0, 2, 1, 3).reshape(batch, steps_n - 1, 4 * group)
        else:
            init = init.reshape(batch * robots, 4)
            step = step.reshape(batch * robots, steps_n - 1, 4)
        return init, step

    def forecast(self, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
        """``(batch, robot, time, 3)`` poses; ``[:, :, 0]`` is ``initial_pose``; headings in ``(-pi, pi]``."""
        check_forecast_inputs(initial_pose, controls, dt_s)
        batch, robots, steps_n, _ = controls.shape
        if steps_n == 1:
            return initial_pose[:, :, None].clone()
        init, step = self.features(initial_pose, controls)
        out = self.core(init, step)  # (S, T-1, 3 G)
        if self.spec.layout == "joint":
            out = out.reshape(batch, steps_n - 1, robots, 3).permute(0, 2, 1, 3)
        else:
            out = out.reshape(batch, robots, steps_n - 1, 3)
        sc = self.spec.scales
        d_pos = out[..., :2] * (sc.v_std * dt_s)  # (B, R, T-1, 2)
        d_theta = out[..., 2] * (sc.omega_std * dt_s)  # (B, R, T-1)
        theta0 = initial_pose[..., 2:3]  # (B, R, 1)
        zero = torch.zeros_like(d_theta[..., :1])
        if self.spec.residual == "increments":
            theta = theta0 + torch.cat((zero, torch.cumsum(d_theta, dim=-1)), dim=-1)  # (B, R, T)
            mid = theta[..., :-1] + 0.5 * d_theta
            c, s = torch.cos(mid), torch.sin(mid)
            dx = c * d_pos[..., 0] - s * d_pos[..., 1]
            dy = s * d_pos[..., 0] + c * d_pos[..., 1]
            x = initial_pose[..., 0:1] + torch.cat((zero, torch.cumsum(dx, dim=-1)), dim=-1)
            y = initial_pose[..., 1:2] + torch.cat((zero, torch.cumsum(dy, dim=-1)), dim=-1)
            return torch.stack((x, y, wrap_angle(theta)), dim=-1)
        base = integrate_unicycle(initial_pose, controls, dt_s)
        c, s = torch.cos(theta0), torch.sin(theta0)
        cx, cy = torch.cumsum(d_pos[..., 0], dim=-1), torch.cumsum(d_pos[..., 1], dim=-1)
        corr = torch.stack((c * cx - s * cy, s * cx + c * cy, torch.cumsum(d_theta, dim=-1)), dim=-1)
        corr = torch.cat((torch.zeros_like(corr[:, :, :1]), corr), dim=2)
        poses = base + corr
        return torch.cat((poses[..., :2], wrap_angle(poses[..., 2:])), dim=-1)


def zero_head(width: int, out_features: int) -> nn.Linear:
    """A linear output head initialised to zero (the untrained model predicts the base trajectory)."""
    head = nn.Linear(width, out_features)
    nn.init.zeros_(head.weight)
    nn.init.zeros_(head.bias)
    return head

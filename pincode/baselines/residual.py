"""The shared frame of the learned baselines: features in, per-step residuals out, poses back.

Every learned baseline (GRU, LSTM, TCN, transformer, and their ``*_full`` twins) is a
:class:`ResidualForecaster`: it turns ``initial_pose (B, R, 3)`` and ``controls (B, R, T, 2)`` (and,
for a ``*_full`` one with a history encoder, each robot's ``history``) into an initial-state vector
and a sequence of ``T - 1`` step features, runs its ``core`` network over them, and accumulates the
``T - 1`` per-step residuals into poses ``(B, R, T, 3)``. The head that emits the residuals starts at
zero, so an untrained model predicts the base trajectory (standing still for ``increments``, the
unicycle for ``unicycle``).

Residual modes (``NetSpec.residual``): step ``k`` emits ``(dx, dy, dtheta)``, in units of
``v_std * dt`` and ``omega_std * dt``.

- ``increments``: the residuals are the pose increments in the robot's body frame: heading
  ``theta_{k+1} = theta_k + dtheta`` and the position increment rotated by the mid-step heading (a
  learned discrete-time unicycle).
- ``unicycle``: corrections in pose space on top of the unicycle integration of the controls. The
  heading correction accumulates, ``c_k = sum_{j<k} dtheta_j``, and turns the rest of the path: each
  unicycle step's displacement is rotated by the mid-step correction ``c_k + dtheta_k / 2`` (what
  integrating at the corrected heading gives), and ``(dx, dy)`` is added in the body frame of the
  corrected mid-step heading; ``theta_k = theta^uni_k + c_k``. (Before issue 28 the corrections were
  summed in the initial frame, so a heading correction changed the output heading but never the
  positions.)

The initial state is read in the site's frame (``NetSpec.scales``: position relative to the train
mean rotated by ``-phi``, heading ``theta - phi``, :mod:`pincode.core.frame`); the residuals are in
body frames. So rotating and translating a lake, scales recomputed, rotates and translates the
forecasts (``tests/model/test_frame_invariance.py``); ``phi = 0`` reads the map's frame. The
``*_full`` inputs (:mod:`pincode.baselines.inputs`) are frame-free too (steps of the history in the
frame of their first pose, headings ``theta - phi``).
"""

from __future__ import annotations

import torch
from torch import nn

from pincode.baselines.inputs import EqualInputs, dead_reckoned_heading
from pincode.baselines.spec import NetSpec
from pincode.core.angles import wrap_angle
from pincode.core.errors import DataError
from pincode.core.unicycle import check_forecast_inputs, integrate_unicycle
from pincode.model.geometry import to_frame


class ResidualForecaster(nn.Module):
    """Base class: subclasses implement :meth:`core`; ``forecast`` follows the models'
    ``forecast(initial_pose, controls, dt_s, history=None)`` contract."""

    trained_horizon_s: int
    """Horizon [s] a loaded artifact was trained for, set by the evaluation's loaders (absent otherwise)."""

    def __init__(self, spec: NetSpec) -> None:
        super().__init__()
        self.spec = spec
        self.name = spec.name
        self.inputs = EqualInputs(spec)

    @property
    def history_s(self) -> int:
        """Seconds of history :meth:`forecast` reads before ``t = 0`` (0: none; ``*_full`` with an encoder)."""
        return self.inputs.history_s

    @property
    def plan_context_features(self) -> int:
        """Width of the plan context :meth:`forecast` reads (0: none; a ``*_full`` with ``spec.plan_context``)."""
        return self.inputs.plan_context_features

    # -- subclasses ---------------------------------------------------------------------------
    def core(self, init: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
        """``init (S, init_features)``, ``steps (S, T-1, step_features)`` -> residuals ``(S, T-1, out_features)``."""
        raise NotImplementedError

    # -- shared -------------------------------------------------------------------------------
    def features(
        self,
        initial_pose: torch.Tensor,
        controls: torch.Tensor,
        dt_s: float = 1.0,
        context: torch.Tensor | None = None,
        given: torch.Tensor | None = None,
        plan_context: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Scaled inputs in the sequence layout.

        Args:
            initial_pose: ``(B, R, 3)``; controls: ``(B, R, T, 2)`` (already corrected for a ``*_full``
                baseline with history); dt_s: spacing [s]; context: ``(B, R, K)`` history context or None;
            given: ``(B, R, T, 2)`` the controls before any correction (the idle flag's; None: ``controls``).
            plan_context: ``(B, R, PLAN_CONTEXT_FEATURES)`` each robot's plan context, or None (nothing known);
                read only by a spec with ``plan_context``.

        Returns ``init (S, spec.init_features)`` and ``steps (S, T-1, spec.step_features)``, where ``S = B * R / G``
        for ``G`` robots per sequence.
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
        extra = self.inputs.init_extra(initial_pose[..., 2], context, plan_context)
        if extra is not None:
            init = torch.cat((init, extra.to(init.dtype)), dim=-1)  # (B, R, 4 + E0)
        scaled = controls / controls.new_tensor((sc.v_std, sc.omega_std))
        step = torch.cat((scaled[:, :, :-1], scaled[:, :, 1:]), dim=-1)  # (B, R, T-1, 4)
        extra_steps = self.inputs.step_extra(initial_pose[..., 2], controls, dt_s, given)
        if extra_steps is not None:
            step = torch.cat((step, extra_steps.to(step.dtype)), dim=-1)  # (B, R, T-1, 4 + E)
        group = self.spec.group
        if self.spec.layout == "joint":
            if robots != group:
                raise DataError(f"{self.name} (joint layout) was built for {group} robots, got {robots}")
            init = init.reshape(batch, -1)
            step = step.permute(0, 2, 1, 3).reshape(batch, steps_n - 1, -1)
        else:
            init = init.reshape(batch * robots, -1)
            step = step.reshape(batch * robots, steps_n - 1, -1)
        return init, step

    def forecast(
        self,
        initial_pose: torch.Tensor,
        controls: torch.Tensor,
        dt_s: float,
        history: torch.Tensor | None = None,
        plan_context: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Poses over the horizon.

        Args:
            initial_pose: ``(B, R, 3)`` poses at t = 0 [m, m, rad]; controls: ``(B, R, T, 2)`` ``v, omega``
                [m/s, rad/s]; dt_s: sample spacing [s].
            history: ``(B, R, Hh, 5)`` logged ``x, y, theta, v, omega`` at ``t = -Hh .. -1`` (NaN where not
                logged), ``Hh >= history_s``; None: nothing logged; ignored when :attr:`history_s` is 0.
            plan_context: ``(B, R, PLAN_CONTEXT_FEATURES)`` each robot's plan context
                (:mod:`pincode.data.plan_context`), None: nothing known; ignored when
                :attr:`plan_context_features` is 0.

        Returns:
            ``(B, R, T, 3)`` poses; ``[:, :, 0]`` is ``initial_pose``; headings in ``(-pi, pi]``.
        """
        check_forecast_inputs(initial_pose, controls, dt_s)
        batch, robots, steps_n, _ = controls.shape
        if steps_n == 1:
            return initial_pose[:, :, None].clone()
        given = controls
        controls, context = self.inputs.prepare(history, initial_pose, controls, dt_s)
        init, step = self.features(initial_pose, controls, dt_s, context, given, plan_context)
        out = self.core(init, step)  # (S, T-1, 3 G)
        if self.spec.layout == "joint":
            out = out.reshape(batch, steps_n - 1, robots, 3).permute(0, 2, 1, 3)
        else:
            out = out.reshape(batch, robots, steps_n - 1, 3)
        sc = self.spec.scales
        d_pos = out[..., :2] * (sc.v_std * dt_s)  # (B, R, T-1, 2)
        d_theta = out[..., 2] * (sc.omega_std * dt_s)  # (B, R, T-1)
        if self.spec.residual == "increments":
            return accumulate_increments(initial_pose, d_pos, d_theta)
        return correct_unicycle(initial_pose, controls, dt_s, d_pos, d_theta)


def _rotate(x: torch.Tensor, y: torch.Tensor, angle: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    c, s = torch.cos(angle), torch.sin(angle)
    return c * x - s * y, s * x + c * y


def _from_start(start: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
    """``(B, R, T)``: ``start (B, R, 1)`` then its running sum with ``steps (B, R, T-1)``."""
    return start + torch.cat((torch.zeros_like(steps[..., :1]), torch.cumsum(steps, dim=-1)), dim=-1)


def accumulate_increments(initial_pose: torch.Tensor, d_pos: torch.Tensor, d_theta: torch.Tensor) -> torch.Tensor:
    """``increments`` mode: body-frame increments ``d_pos (B, R, T-1, 2)`` [m] and ``d_theta (B, R, T-1)``
    [rad] accumulated from ``initial_pose (B, R, 3)`` -> ``(B, R, T, 3)`` (headings wrapped)."""
    theta = _from_start(initial_pose[..., 2:3], d_theta)  # (B, R, T)
    dx, dy = _rotate(d_pos[..., 0], d_pos[..., 1], theta[..., :-1] + 0.5 * d_theta)
    x, y = _from_start(initial_pose[..., 0:1], dx), _from_start(initial_pose[..., 1:2], dy)
    return torch.stack((x, y, wrap_angle(theta)), dim=-1)


def correct_unicycle(
    initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float, d_pos: torch.Tensor, d_theta: torch.Tensor
) -> torch.Tensor:
    """``unicycle`` mode: the unicycle of ``controls (B, R, T, 2)`` corrected in pose space (module docstring).

    ``d_pos (B, R, T-1, 2)`` [m] in the body frame of the corrected mid-step heading, ``d_theta
    (B, R, T-1)`` [rad] heading corrections; zero corrections give the unicycle exactly. Returns
    ``(B, R, T, 3)`` (headings wrapped).
    """
    base = integrate_unicycle(initial_pose, controls, dt_s)  # (B, R, T, 3)
    turn = _from_start(torch.zeros_like(d_theta[..., :1]), d_theta)  # (B, R, T): c_k
    mid_turn = turn[..., :-1] + 0.5 * d_theta  # (B, R, T-1)
    step = base[..., 1:, :2] - base[..., :-1, :2]  # the unicycle's displacement per step
    # (R(m) - I) step, with cos m - 1 = -2 sin^2(m / 2) (exact zero for m = 0)
    s, h = torch.sin(mid_turn), -2 * torch.sin(0.5 * mid_turn) ** 2
    swing_x = h * step[..., 0] - s * step[..., 1]
    swing_y = s * step[..., 0] + h * step[..., 1]
    heading = dead_reckoned_heading(initial_pose[..., 2], controls, dt_s) + turn  # corrected, unwrapped
    px, py = _rotate(d_pos[..., 0], d_pos[..., 1], 0.5 * (heading[..., :-1] + heading[..., 1:]))
    zero = torch.zeros_like(turn[..., :1])
    x = base[..., 0] + _from_start(zero, swing_x + px)
    y = base[..., 1] + _from_start(zero, swing_y + py)
    return torch.stack((x, y, wrap_angle(base[..., 2] + turn)), dim=-1)


def zero_head(width: int, out_features: int) -> nn.Linear:
    """A linear output head initialised to zero (the untrained model predicts the base trajectory)."""
    head = nn.Linear(width, out_features)
    nn.init.zeros_(head.weight)
    nn.init.zeros_(head.bias)
    return head

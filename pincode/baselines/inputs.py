"""What a ``*_full`` learned baseline reads besides the controls and the initial state: PINCoDE's inputs.

A ``*_full`` baseline (``gru_full``, ``lstm_full``, ``tcn_full``, ``transformer_full``;
:attr:`NetSpec.full <pincode.baselines.spec.NetSpec.full>`) sees what PINCoDE sees:

- **history** (``spec.history_s > 0``, PINCoDE's ``history_s``): the same
  :class:`~pincode.model.history.HistoryEncoder` over each robot's last ``history_s`` seconds. Its
  context ``(B, R, K)`` is appended to the robot's initial-state features, and the controls are
  corrected by the robot's online odometry calibration (``history_calibration``) and the learnt
  correction (``history_correction``, identity at initialisation) before anything reads them: the
  network's step features and, in ``unicycle`` residual mode, the base integration (as PINCoDE's
  control path is built from the corrected controls). No history (``history=None``) means nothing
  logged: every step masked, the encoder's zero-coverage context and the prior calibration.
- **heading** (every ``*_full``): the site-frame heading ``theta - phi`` (``phi``: the site's
  orientation, :mod:`pincode.core.frame`) as ``cos, sin`` of it and of ``4 (theta - phi)``, the
  features PINCoDE's field reads (:class:`~pincode.model.vector_field.PathFeatures`). The initial
  state gains ``cos, sin 4 (theta0 - phi)`` (it has ``cos, sin (theta0 - phi)`` already); step
  ``k -> k+1`` gains the four features of the mid-step heading dead-reckoned from the (corrected)
  controls, ``theta0 + sum of trapezoid omega dt`` (the unicycle's heading). PINCoDE reads the heading
  of its own latent; a network that is not autoregressive in its poses has the controls' heading.

- **plan context** (``spec.plan_context``, when PINCoDE has its ``plan_context``): the initial state gains
  each robot's plan context (:mod:`pincode.data.plan_context`), what PINCoDE's field and reader read.
- **idle flag** (``spec.idle``, when PINCoDE has its ``idle_channel``): step ``k -> k+1`` gains whether the
  controls move again at or after each of its two samples (``1 - idle_after_motion``, read from the
  controls as given, before any correction), which PINCoDE's path reads over the whole horizon.

The plain baselines (``gru``, ...) read none of these, so a row's name says what it saw.
"""

from __future__ import annotations

import torch
from torch import nn

from pincode.baselines.spec import NetSpec
from pincode.data.plan_context import PLAN_CONTEXT_FEATURES, plan_context_tensor
from pincode.model.control_path import idle_after_motion
from pincode.model.history import HistoryEncoder, history_summary


def heading_features(theta: torch.Tensor, multiples: tuple[int, ...] = (1, 4)) -> torch.Tensor:
    """``(..., 2 len(multiples))``: ``cos, sin`` of ``m theta`` for each ``m`` of ``multiples`` (``theta`` [rad])."""
    return torch.cat([torch.stack((torch.cos(m * theta), torch.sin(m * theta)), dim=-1) for m in multiples], dim=-1)


def dead_reckoned_heading(theta0: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
    """``(B, R, T)`` headings [rad] (not wrapped) from ``theta0 (B, R)`` turning at ``controls[..., 1]``
    ``(B, R, T)`` [rad/s], trapezoid per step (the unicycle's RK4 heading for linearly interpolated controls)."""
    omega = controls[..., 1]
    turn = 0.5 * (omega[..., :-1] + omega[..., 1:]) * dt_s  # (B, R, T-1)
    return theta0.unsqueeze(-1) + torch.cat((torch.zeros_like(turn[..., :1]), torch.cumsum(turn, dim=-1)), dim=-1)


class EqualInputs(nn.Module):
    """The history encoder (or none) and the heading switch of one baseline spec (see the module docstring)."""

    def __init__(self, spec: NetSpec) -> None:
        super().__init__()
        self.heading = spec.heading
        self.idle = spec.idle
        self.plan_context = spec.plan_context
        self.plan_context_features = PLAN_CONTEXT_FEATURES if spec.plan_context else 0
        self.phi = float(spec.scales.phi)
        self.history_encoder = (
            HistoryEncoder(
                spec.history_s,
                spec.history_hidden,
                spec.history_features,
                spec.scales.v_std,
                spec.scales.omega_std,
                correction=spec.history_correction,
                calibrate=spec.history_calibration,
                calibrate_controls=spec.calibrate_controls,
            )
            if spec.uses_history
            else None
        )

    @property
    def history_s(self) -> int:
        """Seconds of history :meth:`prepare` reads (0: none)."""
        return 0 if self.history_encoder is None else self.history_encoder.history_s

    def prepare(
        self, history: torch.Tensor | None, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The controls every part reads and the history context.

        Args:
            history: ``(B, R, Hh, 5)`` logged ``x, y, theta, v, omega`` before ``t = 0`` (NaN: not logged) or
                None (nothing logged); ignored without a history encoder.
            initial_pose: ``(B, R, 3)`` [m, m, rad]; controls: ``(B, R, T, 2)`` [m/s, rad/s]; dt_s: spacing [s].

        Returns:
            ``(B, R, T, 2)`` controls (corrected by the online calibration and the learnt correction;
            ``controls`` itself without an encoder) and the ``(B, R, K)`` context (None without one).
        """
        encoder = self.history_encoder
        if encoder is None:
            return controls, None
        summary, fit = history_summary(encoder, history, initial_pose, controls[:, :, 0], dt_s)
        corrected = encoder.correct(summary, fit, controls.float()).to(controls.dtype)
        return corrected, encoder.head(summary).to(controls.dtype)

    def init_extra(
        self, theta0: torch.Tensor, context: torch.Tensor | None, plan_context: torch.Tensor | None = None
    ) -> torch.Tensor | None:
        """``(B, R, E0)`` extra initial-state features: ``cos, sin 4 theta0`` (site frame, ``theta0 (B, R)``
        [rad] in the map's frame), the history context, then with :attr:`plan_context` each robot's plan
        context (``(B, R, PLAN_CONTEXT_FEATURES)``; None: nothing known); None when there are none."""
        parts = []
        if self.heading:
            parts.append(heading_features(theta0 - self.phi, (4,)))
        if context is not None:
            parts.append(context)
        if self.plan_context:
            parts.append(plan_context_tensor(plan_context, theta0).to(theta0.dtype))
        return torch.cat(parts, dim=-1) if parts else None

    def step_extra(
        self, theta0: torch.Tensor, controls: torch.Tensor, dt_s: float, given: torch.Tensor | None = None
    ) -> torch.Tensor | None:
        """``(B, R, T-1, E)`` per-step extras, or None without any: the heading features of each step's mid
        heading (site frame, 4), then with the idle flag whether the controls as ``given`` (``(B, R, T, 2)``,
        before any correction; None: ``controls``) move again at or after the step's two samples (2)."""
        parts = []
        if self.heading:
            theta = dead_reckoned_heading(theta0 - self.phi, controls, dt_s)  # (B, R, T)
            parts.append(heading_features(0.5 * (theta[..., :-1] + theta[..., 1:])))
        if self.idle:
            ahead = 1.0 - idle_after_motion(controls if given is None else given).to(controls.dtype)  # (B, R, T)
            parts.append(torch.stack((ahead[..., :-1], ahead[..., 1:]), dim=-1))
        return torch.cat(parts, dim=-1) if parts else None

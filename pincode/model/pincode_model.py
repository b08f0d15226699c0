"""PINCoDE: an autoencoder and a latent neural CDE driven by the reference controls.

``forecast(initial_pose, controls, dt_s) -> poses`` (the contract every model and baseline
follows, docs/architecture.md). Both layouts run the same steps:

1. encode the initial state: joint ``z0 = E(S_0)`` ``(B, 3N)``; per_robot ``z0_i = E(s_i0)`` in
   robot i's initial frame ``(B, R, L)`` (robots are a batch dimension, never a Python loop);
2. read the whole reference with the reference reader when the model has one (per robot, non-causal,
   identity at initialisation, :mod:`pincode.model.reference_reader`), then build the control path
   (joint ``(B, T, 1 + 2N)``, per_robot ``(B, R, T, 3)``, 4 with the idle channel) and integrate
   ``dz = f(z) dX`` with the solver, the latent at every sample;
3. decode every latent to poses (per_robot: back from each robot's initial frame to the site);
4. per_robot with the after-plan head: add its learnt drift over the samples after the known plans end
   (:mod:`pincode.model.after_plan`).

Nothing depends on the map's frame but through ``stats`` (the train split's mean position and the
site's orientation ``phi``, :mod:`pincode.core.frame`): per_robot positions are relative to each
robot's start (and its neighbours' to its start pose), the history is read as steps in the frame of
each step's first pose, and the path features' heading is ``theta - phi``; the joint autoencoder
reads positions relative to the train mean rotated by ``-phi`` and headings ``theta - phi``. Rotating
and translating every pose of a lake, stats recomputed, rotates and translates the forecasts
(``tests/model/test_frame_invariance.py``).
"""

from __future__ import annotations

import torch
from torch import nn

from pincode.core.errors import DataError
from pincode.core.stats import NormStats
from pincode.data.plan_context import PLAN_CONTEXT_FEATURES, plan_context_tensor
from pincode.model.after_plan import AfterPlanHead
from pincode.model.autoencoder import PoseAutoencoder
from pincode.model.config import ModelConfig
from pincode.model.control_path import control_path, idle_after_motion, path_channels
from pincode.model.geometry import SITE_POSITION_FEATURES, site_position, to_local, to_site
from pincode.model.history import HistoryEncoder, history_summary
from pincode.model.reference_reader import ReferenceReader
from pincode.model.solver import LatentSolver, TorchcdeRK4
from pincode.model.vector_field import BoundField, PathFeatures, VectorField, neighbourhood, path_features_width


def make_solver(config: ModelConfig) -> LatentSolver:
    """The backend named by ``config.solver`` at ``config.step_s``."""
    if config.solver == "fixed_rk4":
        from pincode.model.fixed_rk4 import FixedRK4

        return FixedRK4(config.step_s)
    return TorchcdeRK4(config.step_s)


class PINCoDE(nn.Module):
    """The PINCoDE forecaster (both layouts and the ablations), built from a :class:`ModelConfig`.

    Args:
        config: the architecture.
        stats: train-split normalisation stats (a ``NormStats``, ``NormStats`` or mapping).
        solver: the CDE backend (default: ``config.solver`` at ``config.step_s``, :func:`make_solver`).
    """

    def __init__(self, config: ModelConfig, stats, solver: LatentSolver | None = None) -> None:
        super().__init__()
        self.config = config
        self.stats: NormStats = NormStats.coerce(stats)
        self.name = config.name
        self.joint = config.layout == "joint"
        self.autoencoder = PoseAutoencoder(config, self.stats)
        self.plan_context_features = PLAN_CONTEXT_FEATURES if config.uses_plan_context else 0
        self.context_features = (
            (config.history_features if config.uses_history else 0)
            + self.plan_context_features
            + (SITE_POSITION_FEATURES if config.uses_site_position else 0)
        )
        self.vector_field = VectorField(
            config.latent_size,
            path_channels(config.n_robots, self.joint, config.controls, config.uses_idle_channel),
            config.field_hidden,
            config.field_hidden_layers,
            zero_init=config.zero_init_field,
            interaction_features=config.interaction_features if config.interaction else 0,
            scale=config.field_scale,
            unicycle_prior=config.uses_unicycle_prior,
            fleet_prior_robots=config.n_robots if config.uses_joint_unicycle_prior else 0,
            extra_features=(
                path_features_width(config.field_heading, config.uses_idle_channel) if config.uses_path_features else 0
            )
            + self.context_features,
        )
        self.history_encoder = (
            HistoryEncoder(
                config.history_s,
                config.history_hidden,
                config.history_features,
                self.stats.v_std,
                self.stats.omega_std,
                config.history_correction,
                config.history_calibration,
                config.calibrate_controls,
            )
            if config.uses_history
            else None
        )
        self.reference_reader = (
            ReferenceReader(
                config.reference_reader,
                self.stats.v_std,
                self.stats.omega_std,
                config.time_scale_s,
                self.context_features,
            )
            if config.uses_reference_reader
            else None
        )
        self.after_plan_head = (
            AfterPlanHead(config.after_plan_head, self.context_features, self.stats.phi, config.time_scale_s)
            if config.uses_after_plan_head
            else None
        )
        self.solver: LatentSolver = solver or make_solver(config)

    def freeze_autoencoder(self, frozen: bool = True) -> None:
        """Freeze (or unfreeze) the autoencoder's weights (it is pretrained, then frozen)."""
        for p in self.autoencoder.parameters():
            p.requires_grad_(not frozen)

    @property
    def history_s(self) -> int:
        """Seconds of history :meth:`forecast` needs before ``t = 0`` (0: none)."""
        return self.config.history_s if self.config.uses_history else 0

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
            initial_pose: ``(B, R, 3)`` poses at t = 0 [m, m, rad]; joint needs ``R == n_robots``.
            controls: ``(B, R, T, 2)`` reference ``v, omega`` [m/s, rad/s], ``T >= 2``.
            dt_s: sample spacing [s].
            history: ``(B, R, Hh, 5)`` logged ``x, y, theta, v, omega`` at ``t = -Hh .. -1`` (NaN where
                not logged), ``Hh >= history_s``; None: nothing logged (every robot forecast as a new one);
                ignored when :attr:`history_s` is 0.
            plan_context: ``(B, R, PLAN_CONTEXT_FEATURES)`` each robot's plan context
                (:mod:`pincode.data.plan_context`); None: nothing known of any robot's plan
                (:func:`~pincode.data.plan_context.no_context`); ignored by a model without
                :attr:`~pincode.model.config.ModelConfig.plan_context`.

        Returns:
            ``(B, R, T, 3)`` predicted poses; ``[:, :, 0]`` is the decoded initial state.
        """
        if initial_pose.ndim != 3 or initial_pose.shape[-1] != 3:
            raise DataError(f"initial_pose must be (batch, robot, 3), got {tuple(initial_pose.shape)}")
        if controls.shape[:2] != initial_pose.shape[:2]:
            raise DataError(f"controls {tuple(controls.shape)} do not match initial_pose {tuple(initial_pose.shape)}")
        if self.joint and initial_pose.shape[1] != self.config.n_robots:
            raise DataError(
                f"the joint model was built for {self.config.n_robots} robots, got {initial_pose.shape[1]}"
                " (use the per_robot layout for other fleet sizes)"
            )
        initial_pose = initial_pose.float()
        given = controls.float()  # the reference as given, before any correction
        rest = idle_after_motion(given) if self.config.uses_idle_channel or self.after_plan_head is not None else None
        idle = rest if self.config.uses_idle_channel else None
        past = None
        if self.history_encoder is not None:
            summary, fit = self._history_summary(history, initial_pose, controls, dt_s)
            past = self.history_encoder.head(summary)
            controls = self.history_encoder.correct(summary, fit, controls.float())
        if self.plan_context_features:
            plans = plan_context_tensor(plan_context, initial_pose)
            past = plans if past is None else torch.cat((past, plans), dim=-1)
        if self.config.uses_site_position:
            where = site_position(initial_pose, self.stats)
            past = where if past is None else torch.cat((past, where), dim=-1)
        if self.reference_reader is not None:
            controls = self.reference_reader(controls, dt_s, past, given)
        path = control_path(
            controls, dt_s, self.stats, self.config.time_scale_s, self.joint, self.config.controls, idle
        )
        if self.joint:
            z0 = self.autoencoder.encode(initial_pose)  # (B, L)
            z = self.solver.integrate(BoundField(self.vector_field, None), z0, path)  # (B, T, L)
            return self.autoencoder.decode(z).permute(0, 2, 1, 3)  # (B, T, R, 3) -> (B, R, T, 3)
        local0 = to_local(initial_pose.unsqueeze(2), initial_pose)[:, :, 0]  # (B, R, 3), zeros up to rounding
        z0 = self.autoencoder.encode(local0)  # (B, R, L)
        context = None
        if self.config.interaction:
            context = neighbourhood(initial_pose, self.config.interaction_radius_m, self.stats.pos_std)
        features = None
        if self.config.uses_path_features:
            theta0 = initial_pose[..., 2] - self.stats.phi if self.stats.phi else initial_pose[..., 2]  # site frame
            features = PathFeatures(
                theta0,
                self.stats.pos_std,
                self.stats.v_std,
                self.stats.omega_std,
                self.config.field_heading,
                self.config.time_scale_s if self.config.uses_idle_channel else 0.0,
            )
        z = self.solver.integrate(BoundField(self.vector_field, context, features, past), z0, path)  # (B, R, T, L)
        poses = to_site(self.autoencoder.decode(z), initial_pose)
        if self.after_plan_head is not None:
            assert rest is not None  # computed above whenever the model has the head
            poses = self.after_plan_head(poses, rest, dt_s, past)
        return poses

    def _history_summary(
        self, history: torch.Tensor | None, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The history encoder's per-robot summary (:func:`~pincode.model.history.history_summary`)."""
        assert self.history_encoder is not None  # called only for a model that reads history
        return history_summary(self.history_encoder, history, initial_pose, controls[:, :, 0], dt_s)

    def forward(
        self,
        initial_pose: torch.Tensor,
        controls: torch.Tensor,
        dt_s: float,
        history: torch.Tensor | None = None,
        plan_context: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Same as :meth:`forecast`."""
        return self.forecast(initial_pose, controls, dt_s, history, plan_context)

    def autoencoder_poses(self, poses: torch.Tensor) -> torch.Tensor:
        """The poses the autoencoder is trained on, from ``(B, R, T, 3)`` window poses.

        joint: every sample's fleet pose ``(B*T, R, 3)``; per_robot: every sample in its robot's
        initial frame ``(B*R*T, 3)`` (the poses the decoder must produce along a forecast).
        """
        if self.joint:
            return poses.permute(0, 2, 1, 3).reshape(-1, poses.shape[1], 3)
        return to_local(poses, poses[:, :, 0]).reshape(-1, 3)

    def n_parameters(self, part: str = "all") -> int:
        """Parameter count of ``"all"``, ``"autoencoder"``, ``"vector_field"``, ``"history_encoder"`` (0
        without one) or ``"active"``: what the CDE stage trains, everything but the frozen autoencoder
        (the vector field, the history encoder and the reference reader; the learned baselines are sized to it)."""
        if part == "active":
            return self.n_parameters("all") - self.n_parameters("autoencoder")
        if part == "history_encoder" and self.history_encoder is None:
            return 0
        modules = {"all": self, "autoencoder": self.autoencoder, "vector_field": self.vector_field}
        module = self.history_encoder if part == "history_encoder" else modules[part]
        assert module is not None
        return sum(p.numel() for p in module.parameters())

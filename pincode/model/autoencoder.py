"""The pose autoencoder: 5-layer MLPs between poses and the latent the CDE integrates.

Heading enters as ``(cos, sin)`` and is decoded with atan2; positions are normalised. Two layouts:

- ``joint``: one code for the fleet. ``encode`` maps ``(..., R, 3)`` site-frame poses to ``(..., 3N)``
  (positions normalised by the train split's mean and ``pos_std``, and with the stats' site
  orientation ``phi`` read in the site's own frame: positions rotated by ``-phi`` about the mean,
  headings ``theta - phi``; ``phi = 0`` is the map's frame, as before); ``decode`` is the inverse.
- ``per_robot``: one code per robot with shared weights. ``encode`` maps ``(..., 3)`` poses in the
  robot's initial frame (positions divided by ``pos_std``) to ``(..., latent_per_robot)``.
"""

from __future__ import annotations

import torch
from torch import nn

from pincode.core.stats import NormStats
from pincode.model.config import ModelConfig
from pincode.model.geometry import features_to_pose, from_frame, pose_features, to_frame
from pincode.model.mlp import SkipMLP, mlp

FEATURES_PER_POSE = 4
"""``(x, y, cos theta, sin theta)``."""


class PoseAutoencoder(nn.Module):
    """Encoder and decoder MLPs of ``config.ae_layers`` linear layers, hidden ``config.ae_hidden``."""

    def __init__(self, config: ModelConfig, stats: NormStats) -> None:
        super().__init__()
        self.joint = config.layout == "joint"
        self.n_robots = config.n_robots
        n_in = FEATURES_PER_POSE * (config.n_robots if self.joint else 1)
        build = SkipMLP if config.ae_skip else mlp
        self.encoder = build(n_in, config.ae_hidden, config.latent_size, config.ae_layers)
        self.decoder = build(config.latent_size, config.ae_hidden, n_in, config.ae_layers)
        # per_robot poses are in each robot's initial frame: no offset, only the scale.
        self.x0 = stats.x_mean if self.joint else 0.0
        self.y0 = stats.y_mean if self.joint else 0.0
        self.scale = stats.pos_std
        self.phi = stats.phi if self.joint else 0.0  # per_robot headings are relative to the robot's own

    def to_features(self, poses: torch.Tensor) -> torch.Tensor:
        """``(..., 3)`` poses -> ``(..., 4)`` the encoder's input features (see the module docstring)."""
        if self.phi == 0.0:  # the map's frame, exactly as before the site orientation existed
            return pose_features(poses, self.x0, self.y0, self.scale)
        return pose_features(to_frame(poses, self.x0, self.y0, self.phi), 0.0, 0.0, self.scale)

    def to_poses(self, features: torch.Tensor) -> torch.Tensor:
        """Inverse of :meth:`to_features`: ``(..., 4) -> (..., 3)`` poses, headings in ``(-pi, pi]``."""
        if self.phi == 0.0:
            return features_to_pose(features, self.x0, self.y0, self.scale)
        return from_frame(features_to_pose(features, 0.0, 0.0, self.scale), self.x0, self.y0, self.phi)

    def encode(self, poses: torch.Tensor) -> torch.Tensor:
        """Poses -> latent: joint ``(..., R, 3) -> (..., 3N)``; per_robot ``(..., 3) -> (..., L)``."""
        features = self.to_features(poses)
        if self.joint:
            if poses.shape[-2] != self.n_robots:
                raise ValueError(f"joint autoencoder expects {self.n_robots} robots, got poses {tuple(poses.shape)}")
            features = features.flatten(-2)
        return self.encoder(features)

    def decode(self, latent: torch.Tensor) -> torch.Tensor:
        """Latent -> poses (inverse shapes of :meth:`encode`); headings wrapped to (-pi, pi]."""
        features = self.decoder(latent).float()
        if self.joint:
            features = features.unflatten(-1, (self.n_robots, FEATURES_PER_POSE))
        return self.to_poses(features)

    def forward(self, poses: torch.Tensor) -> torch.Tensor:
        """Reconstructed poses, same shape as ``poses``."""
        return self.decode(self.encode(poses))

    def feature_error(self, poses: torch.Tensor) -> torch.Tensor:
        """Reconstruction MSE in feature space (normalised positions and cos/sin): the AE's training loss."""
        target = self.to_features(poses)
        latent = self.encode(poses)
        out = self.decoder(latent).float()
        if self.joint:
            out = out.unflatten(-1, (self.n_robots, FEATURES_PER_POSE))
        return torch.mean((out - target) ** 2)

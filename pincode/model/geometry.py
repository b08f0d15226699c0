"""Pose geometry shared by the model and the losses: angle wrapping, frames, pose features.

Poses are ``(..., 3)`` tensors ``x, y, theta`` [m, m, rad]. The autoencoder sees a pose as four
features ``((x - x0) / s, (y - y0) / s, cos theta, sin theta)`` and decodes heading with atan2;
:func:`to_frame` / :func:`from_frame` turn site poses into the site's own frame (its orientation
``phi``) and back.
"""

from __future__ import annotations

import math

import torch

from pincode.core.angles import wrap_angle


def to_local(poses: torch.Tensor, origin: torch.Tensor) -> torch.Tensor:
    """Poses expressed in the frame of ``origin``.

    Args:
        poses: ``(B, R, T, 3)`` site-frame poses.
        origin: ``(B, R, 3)`` one frame per robot (usually its pose at t = 0).

    Returns:
        ``(B, R, T, 3)``: position rotated by ``-theta0`` about ``(x0, y0)``, heading ``theta - theta0``.
    """
    o = origin.unsqueeze(2)
    dx, dy = poses[..., 0] - o[..., 0], poses[..., 1] - o[..., 1]
    c, s = torch.cos(o[..., 2]), torch.sin(o[..., 2])
    return torch.stack((c * dx + s * dy, -s * dx + c * dy, wrap_angle(poses[..., 2] - o[..., 2])), dim=-1)


def to_site(local: torch.Tensor, origin: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`to_local`: ``(B, R, T, 3)`` local poses back to the site frame."""
    o = origin.unsqueeze(2)
    c, s = torch.cos(o[..., 2]), torch.sin(o[..., 2])
    x = o[..., 0] + c * local[..., 0] - s * local[..., 1]
    y = o[..., 1] + s * local[..., 0] + c * local[..., 1]
    return torch.stack((x, y, wrap_angle(local[..., 2] + o[..., 2])), dim=-1)


def to_frame(poses: torch.Tensor, x0: float, y0: float, phi: float) -> torch.Tensor:
    """``(..., 3)`` poses in the frame at ``(x0, y0)`` [m] turned by ``phi`` [rad] (the site's frame,
    :mod:`pincode.core.frame`): position rotated by ``-phi`` about ``(x0, y0)``, heading ``theta - phi``
    (not wrapped: the models read its cos and sin)."""
    c, s = math.cos(phi), math.sin(phi)
    dx, dy = poses[..., 0] - x0, poses[..., 1] - y0
    return torch.stack((c * dx + s * dy, -s * dx + c * dy, poses[..., 2] - phi), dim=-1)


def from_frame(poses: torch.Tensor, x0: float, y0: float, phi: float) -> torch.Tensor:
    """Inverse of :func:`to_frame` for ``(..., 3)`` poses; headings wrapped to ``(-pi, pi]``."""
    c, s = math.cos(phi), math.sin(phi)
    x, y = poses[..., 0], poses[..., 1]
    return torch.stack((x0 + c * x - s * y, y0 + s * x + c * y, wrap_angle(poses[..., 2] + phi)), dim=-1)


def pose_features(poses: torch.Tensor, x0: float, y0: float, scale: float) -> torch.Tensor:
    """``(..., 3)`` poses -> ``(..., 4)`` features ``((x-x0)/scale, (y-y0)/scale, cos, sin)``."""
    return torch.stack(
        (
            (poses[..., 0] - x0) / scale,
            (poses[..., 1] - y0) / scale,
            torch.cos(poses[..., 2]),
            torch.sin(poses[..., 2]),
        ),
        dim=-1,
    )


def features_to_pose(features: torch.Tensor, x0: float, y0: float, scale: float) -> torch.Tensor:
    """``(..., 4)`` features -> ``(..., 3)`` poses; heading by atan2 (no need for a unit cos/sin)."""
    return torch.stack(
        (features[..., 0] * scale + x0, features[..., 1] * scale + y0, torch.atan2(features[..., 3], features[..., 2])),
        dim=-1,
    )


PI = math.pi


SITE_POSITION_FEATURES = 2
"""Width of :func:`site_position`."""


def site_position(initial_pose: torch.Tensor, stats) -> torch.Tensor:
    """``(B, R, 2)`` float32: each robot's start ``initial_pose (B, R, 3)`` in the site's frame (about the train
    mean position, turned by ``-phi``) ``/ pos_std``: the position every learned baseline's initial state holds.
    ``stats``: the train split's :class:`~pincode.core.stats.NormStats`."""
    site = to_frame(initial_pose.float(), stats.x_mean, stats.y_mean, stats.phi)
    return site[..., :2] / stats.pos_std

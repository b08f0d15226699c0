"""The CDE vector field ``f(z) -> dz/dX``: an MLP with a final tanh shaped ``(latent, channels)``.

With the per_robot layout an optional interaction term lets each robot's field see its
neighbours: messages ``g(z_j, rel_ij)`` from every other robot ``j`` (``rel_ij``: robot j's initial
pose in robot i's initial frame) pooled with weights ``exp(-d_ij / radius)`` of the distance at
t = 0, normalised over ``j``. The weights are fixed over the horizon; the messages follow the latents.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from pincode.model.geometry import pose_features, to_local
from pincode.model.mlp import mlp, zero_last
from pincode.model.packed_mlp import packed_mlp


@dataclass(frozen=True)
class Neighbourhood:
    """Who sees whom, computed once from the initial poses.

    Attributes:
        weights: ``(B, R, R)`` pooling weights of robot j for robot i; zero diagonal, rows sum to 1
            (or 0 for a robot alone).
        relative: ``(B, R, R, 4)`` features of robot j's initial pose in robot i's initial frame.
    """

    weights: torch.Tensor
    relative: torch.Tensor


def neighbourhood(initial_pose: torch.Tensor, radius_m: float, scale_m: float) -> Neighbourhood:
    """The :class:`Neighbourhood` of ``(B, R, 3)`` initial poses."""
    b, r, _ = initial_pose.shape
    # rel[b, i, j] = pose of j in frame of i
    others = initial_pose.unsqueeze(1).expand(b, r, r, 3)  # [b, i, j] = pose j
    rel = to_local(others, initial_pose)  # origin per (b, i), time axis = j
    dist = torch.linalg.vector_norm(rel[..., :2], dim=-1)
    weights = torch.exp(-dist / radius_m) * (1 - torch.eye(r, device=initial_pose.device))
    weights = weights / weights.sum(-1, keepdim=True).clamp_min(1e-12)
    return Neighbourhood(weights, pose_features(rel, 0.0, 0.0, scale_m))


def unicycle_field(z: torch.Tensor, channels: int = 3) -> torch.Tensor:
    """The unicycle as a CDE field on pose features: ``(..., 4) -> (..., 4, channels)``.

    ``z = (x / s, y / s, cos theta, sin theta)`` driven by the path ``(t, D / s, Theta)`` (distance
    and heading integrals): ``d(x/s) = cos dD/s``, ``d(y/s) = sin dD/s``, ``dcos = -sin dTheta``,
    ``dsin = cos dTheta``; the columns of any further channel (the idle one) are zero.
    """
    c, s = z[..., 2], z[..., 3]
    zero = torch.zeros_like(c)
    pad = (zero,) * (channels - 3)
    rows = (
        torch.stack((zero, c, zero, *pad), -1),
        torch.stack((zero, s, zero, *pad), -1),
        torch.stack((zero, zero, -s, *pad), -1),
        torch.stack((zero, zero, c, *pad), -1),
    )
    return torch.stack(rows, dim=-2)


def unicycle_product(z: torch.Tensor, dx: torch.Tensor) -> torch.Tensor:
    """``unicycle_field(z) @ dx`` written out: ``(..., 4)`` for ``z (..., 4)`` and ``dx (..., 3)`` =
    ``(dt, dD, dTheta)``: ``(cos dD, sin dD, -sin dTheta, cos dTheta)``."""
    c, s = z[..., 2], z[..., 3]
    d, th = dx[..., 1], dx[..., 2]
    return torch.stack((c * d, s * d, -s * th, c * th), dim=-1)


def fleet_unicycle_field(z: torch.Tensor, n_robots: int) -> torch.Tensor:
    """The unicycle of every robot as one joint CDE field: ``(..., 4N) -> (..., 4N, 1 + 2N)``.

    ``z`` holds robot i's pose features at ``4i .. 4i+3``; the joint path's channels are
    ``[t, D_1/s, Theta_1, ..., D_N/s, Theta_N]`` (:func:`pincode.model.control_path.control_path`).
    Robot i's rows see only its own two channels: block ``i`` is :func:`unicycle_field` of ``z_i``.
    """
    u = unicycle_field(z.unflatten(-1, (n_robots, 4)))  # (..., N, 4, 3); its time column is zero
    eye = torch.eye(n_robots, dtype=z.dtype, device=z.device)
    blocks = torch.einsum("...iak,ij->...iajk", u[..., 1:], eye)  # (..., N, 4, N, 2)
    blocks = blocks.flatten(-2).flatten(-3, -2)  # (..., 4N, 2N), column 2j + k = channel k of robot j
    return torch.cat((torch.zeros_like(blocks[..., :1]), blocks), dim=-1)


class VectorField(nn.Module):
    """``f(t, z) -> (*batch, latent, channels)``, bounded by a final tanh.

    Args:
        latent: latent size L.
        channels: control path channels C.
        hidden: hidden width.
        hidden_layers: number of hidden layers.
        zero_init: zero the last linear layer (f = 0 at start: the latent stays at z0).
        interaction_features: width F of the interaction message; 0 disables the term.
        scale: the output is ``scale * tanh(...)``.
        unicycle_prior: add :func:`unicycle_field` (the MLP then learns the deviation from it).
        fleet_prior_robots: N > 0 adds :func:`fleet_unicycle_field` for N robots instead (joint layout:
            latent 4N, 1 + 2N channels).
        extra_features: width E of per-time input features beside ``z`` (:class:`PathFeatures`); 0: none.
    """

    def __init__(
        self,
        latent: int,
        channels: int,
        hidden: int,
        hidden_layers: int,
        zero_init: bool = False,
        interaction_features: int = 0,
        scale: float = 1.0,
        unicycle_prior: bool = False,
        fleet_prior_robots: int = 0,
        extra_features: int = 0,
    ) -> None:
        super().__init__()
        self.latent, self.channels, self.scale = latent, channels, scale
        self.extra_features = extra_features
        self.unicycle_prior = unicycle_prior
        self.fleet_prior_robots = fleet_prior_robots
        if unicycle_prior and (latent not in (4,) or channels not in (3, 4)):
            raise ValueError(f"the unicycle prior needs latent 4 and 3 or 4 channels, got {latent} and {channels}")
        if fleet_prior_robots and (latent, channels) != (4 * fleet_prior_robots, 1 + 2 * fleet_prior_robots):
            raise ValueError(
                f"the fleet unicycle prior for {fleet_prior_robots} robots needs latent "
                f"{4 * fleet_prior_robots} and {1 + 2 * fleet_prior_robots} channels, got {latent} and {channels}"
            )
        self.net = mlp(
            latent + interaction_features + extra_features,
            hidden,
            latent * channels,
            hidden_layers + 1,
            final=nn.Tanh(),
        )
        if zero_init:
            zero_last(self.net)
        self.message = mlp(latent + 4, hidden, interaction_features, 2) if interaction_features else None

    def net_output(self, inputs: torch.Tensor) -> torch.Tensor:
        """``net(inputs)`` ``(*batch, in) -> (*batch, L C)``: in inference by oneDNN with packed weights
        (:mod:`pincode.model.packed_mlp`), else as the module."""
        flat = inputs.reshape(-1, inputs.shape[-1])
        packed = packed_mlp(self.net, flat)
        if packed is None:
            return self.net(inputs)
        return packed(flat).view(*inputs.shape[:-1], -1)

    def forward(
        self, t: torch.Tensor, z: torch.Tensor, context: Neighbourhood | None = None, extra: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``z``: ``(*batch, L)`` (``(B, R, L)`` when interacting), ``extra`` ``(*batch, E)`` -> ``(*batch, L, C)``."""
        inputs = z
        if self.message is not None:
            if context is None:
                raise ValueError("the interaction term needs the neighbourhood context")
            b, r, latent = z.shape
            pairs = torch.cat((z.unsqueeze(1).expand(b, r, r, latent), context.relative.to(z.dtype)), dim=-1)
            pooled = torch.einsum("bij,bijf->bif", context.weights.to(z.dtype), self.message(pairs))
            inputs = torch.cat((z, pooled.to(z.dtype)), dim=-1)
        if self.extra_features:
            if extra is None:
                raise ValueError("this vector field reads path features (field_inputs = latent_controls); none given")
            inputs = torch.cat((inputs, extra.to(inputs.dtype)), dim=-1)
        out = self.net_output(inputs).view(*z.shape[:-1], self.latent, self.channels)
        out = out * self.scale if self.scale != 1.0 else out
        if self.unicycle_prior:
            return out + unicycle_field(z, self.channels)
        if self.fleet_prior_robots:
            return out + fleet_unicycle_field(z, self.fleet_prior_robots)
        return out


PATH_FEATURES = 6
"""Width of :class:`PathFeatures`' output."""
HEADING_FEATURES = 4
"""Of those, the site heading's ``cos, sin`` of ``theta`` and ``4 theta`` (dropped by ``heading=False``)."""


def path_features_width(heading: bool = True, idle: bool = False) -> int:
    """Width of :class:`PathFeatures`' output: 6, or 2 (the controls alone) without the heading; one more
    with the idle channel."""
    return (PATH_FEATURES if heading else PATH_FEATURES - HEADING_FEATURES) + int(idle)


class PathFeatures:
    """Per-time inputs of a per_robot field (``field_inputs = latent_controls``), from the path's spline.

    At time ``t``: the current controls ``X'(t)`` back in units of their train stds
    (``v / v_std``, ``omega / omega_std``; the path's distance channel is ``v / pos_std``), and the
    robot's site-frame heading ``theta = theta0 + atan2(z_sin, z_cos)`` as ``cos, sin`` of ``theta``
    and of ``4 theta`` (the four aisle directions of a grid site are one value of ``4 theta``).
    The site frame is the map's turned by the site's orientation ``phi`` (:mod:`pincode.core.frame`):
    the model passes ``theta0 = initial heading - phi``.

    Args:
        theta0: ``(B, R)`` initial headings in the site's frame [rad].
        pos_std, v_std, omega_std: the train stats [m, m/s, rad/s].
        heading: include the four heading features (``False``: the ``pincode_no_heading`` ablation,
            ``(B, R, 2)`` controls only).
        idle_gain: with the idle path channel (:func:`~pincode.model.control_path.control_path`), its
            ``time_scale_s``: the features end with its rate times it, 1 after the controls' last motion and
            0 before; 0: no idle channel.
    """

    def __init__(
        self,
        theta0: torch.Tensor,
        pos_std: float,
        v_std: float,
        omega_std: float,
        heading: bool = True,
        idle_gain: float = 0.0,
    ) -> None:
        self.c0, self.s0 = torch.cos(theta0), torch.sin(theta0)
        self.v_gain, self.w_gain = pos_std / v_std, 1.0 / omega_std
        self.heading = heading
        self.idle_gain = float(idle_gain)
        self.spline = None

    def __call__(self, t: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """``(B, R, 6)`` (``(B, R, 2)`` without the heading) features at ``t`` for latents ``z`` ``(B, R, 4+)``;
        needs a bound spline."""
        if self.spline is None:
            raise ValueError("PathFeatures: no spline bound (the solver binds the control path's spline)")
        return self.at_controls(self.spline.derivative(t), z)

    def at_controls(self, dx: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """The features for path derivative ``dx`` ``(B, R, 3)`` = ``[1 / time_scale, v / pos_std, omega]``
        at the current time (a solver that evaluated ``X'(t)`` already passes it here); ``(B, R, 4)`` with the
        idle channel's rate last."""
        parts = [dx[..., 1] * self.v_gain, dx[..., 2] * self.w_gain]
        if self.heading:
            _, _, _, c, s, _, _, c4, s4 = heading_terms(self.c0, self.s0, z[..., 2], z[..., 3])
            parts += [c, s, c4, s4]
        if self.idle_gain:
            parts.append(dx[..., 3] * self.idle_gain)
        return torch.stack(parts, dim=-1)


def heading_terms(c0: torch.Tensor, s0: torch.Tensor, zc: torch.Tensor, zs: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """``(n, uc, us, c, s, c2, s2, c4, s4)``: the site heading ``theta0 + atan2(zs, zc)`` as ``c, s``
    (cos, sin) and ``c4, s4`` (of ``4 theta``), with the intermediates a hand-written backward needs:
    ``n`` the norm of ``(zc, zs)`` (guarded by 1e-12 under the root), ``(uc, us)`` the unit vector,
    ``c2, s2`` of ``2 theta``. All of the shape of ``zc``; ``c0, s0`` cos and sin of ``theta0``."""
    n = torch.sqrt(zc * zc + zs * zs + 1e-12)
    uc, us = zc / n, zs / n
    c = c0 * uc - s0 * us
    s = s0 * uc + c0 * us
    c2, s2 = c * c - s * s, 2 * c * s
    c4, s4 = c2 * c2 - s2 * s2, 2 * c2 * s2
    return n, uc, us, c, s, c2, s2, c4, s4


class BoundField(nn.Module):
    """A :class:`VectorField` with its context fixed, as the solver calls it: ``f(t, z)``.

    With ``features`` (:class:`PathFeatures`) the solver binds the control path's spline through
    :meth:`bind_spline` before integrating, and the field sees the features at every evaluation.
    ``constant`` ``(B, R, K)`` (the history context) is appended to them, the same at every time.
    """

    def __init__(
        self,
        field: VectorField,
        context: Neighbourhood | None,
        features: PathFeatures | None = None,
        constant: torch.Tensor | None = None,
    ) -> None:
        super().__init__()
        self.field = field
        self.context = context
        self.features = features
        self.constant = constant

    def _extra(self, timed: torch.Tensor | None, z: torch.Tensor) -> torch.Tensor | None:
        if self.constant is None:
            return timed
        constant = self.constant.to(z.dtype).expand(*z.shape[:-1], self.constant.shape[-1])
        return constant if timed is None else torch.cat((timed, constant), dim=-1)

    def bind_spline(self, spline) -> None:
        """Called by the solver with the interpolated control path (``torchcde.CubicSpline``)."""
        if self.features is not None:
            self.features.spline = spline

    def forward(self, t: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        extra = self.features(t, z) if self.features is not None else None
        return self.field(t, z, self.context, self._extra(extra, z))

    def at_controls(self, t: torch.Tensor, z: torch.Tensor, dx: torch.Tensor) -> torch.Tensor:
        """:meth:`forward` with the path derivative ``dx = X'(t)`` given (no spline evaluation)."""
        extra = self.features.at_controls(dx, z) if self.features is not None else None
        return self.field(t, z, self.context, self._extra(extra, z))
